<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS restricted to the loopback interface: for a bench test of leader and
     followers on one computer. On robots, name the Wi-Fi interface instead of lo and
     drop the Peers/multicast lines if multicast works on your network. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo" multicast="false"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
    <!-- Warnings to stderr (the journal under systemd), not a file in the cwd. -->
    <Tracing><Verbosity>warning</Verbosity><OutputFile>stderr</OutputFile></Tracing>
  </Domain>
</CycloneDDS>
