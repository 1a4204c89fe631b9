robot: {id: 1, role: leader}
leader: {source: cmd_vel}
drive: {driver: odrive_can, can: {interface: slcan, channel: /dev/null}, node_ids: [3, 4]}
communication: {domain: 5, max_incoming_v: 1.0}
log: {path: '-'}
