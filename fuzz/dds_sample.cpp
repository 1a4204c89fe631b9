// Fuzz target: a DDS sample as a hostile peer puts it on the wire: CDR bytes (with the
// 4-byte encapsulation header) for the leader's velocity (TwistStamped_) or a leader's
// cmd_vel (Twist_), picked by bit 0 of byte 0. Bit 1 set: a velocity sample's
// header.stamp (its first 8 bytes) is overwritten with the current time before the
// bytes are read, so that inputs reach what lies behind the robot's stamp window
// (a fixed corpus cannot carry a fresh stamp). The velocity writer carries the leader's
// claim in user_data, as a leader's own writer does (dds_link.cpp), so it is accepted. The bytes go through Cyclone's own
// deserialisation (ddsi_serdata_from_ser_iov: the normalisation that a received DATA
// submessage gets), are written into the domain as they are (dds_writecdr), and the robot's
// DdsLink takes them as the robot does every period. Contract: nothing crashes, and a
// sample DdsLink accepts is finite and within communication.max_incoming_v / _omega.
// Cyclone's C library is not instrumented, so coverage counts only this side's code; a
// crash inside Cyclone's deserialisation still shows.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>
#include <dds/ddsi/ddsi_sertype.h>

#include "RosMsgs.h"
#include "fuzz_common.hpp"
#include "robot/config.hpp"
#include "robot/dds_link.hpp"

namespace {

constexpr std::size_t kMaxInput = 4096;  // [B] a TwistStamped_ is under 100 B
constexpr dds_domainid_t kDomain = 231;  // a domain no robot test uses
// No peers, no multicast: this process's participants only see each other.
constexpr const char* kCycloneXml =
    "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/>"
    "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
    "<ParticipantIndex>none</ParticipantIndex><Peers/></Discovery><Tracing>"
    "<Verbosity>severe</Verbosity></Tracing></Domain></CycloneDDS>";

void check(dds_return_t rc, const char* what) {
  if (rc < 0) fuzz::fail("dds_sample", std::string(what) + ": " + dds_strretcode(rc));
}

dds_qos_t* velocity_qos() {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(50));
  dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  return q;
}

// One topic the fuzzer writes raw CDR into, with the type Cyclone built for it. The type
// comes from a serdata that a local reader took: Cyclone 0.10's public API has no other
// way to reach a topic's sertype.
struct RawWriter {
  dds_entity_t writer = 0;
  const ddsi_sertype* type = nullptr;

  RawWriter(dds_entity_t pp, const dds_topic_descriptor_t* desc, const char* name, const void* sample,
            const std::string& user_data) {
    const dds_entity_t topic = dds_create_topic(pp, desc, name, nullptr, nullptr);
    check(topic, "create topic");
    dds_qos_t* q = velocity_qos();
    if (!user_data.empty()) dds_qset_userdata(q, user_data.data(), user_data.size());
    writer = dds_create_writer(pp, topic, q, nullptr);
    check(writer, "create writer");
    const dds_entity_t reader = dds_create_reader(pp, topic, q, nullptr);
    check(reader, "create reader");
    dds_delete_qos(q);
    check(dds_write(writer, sample), "write");
    ddsi_serdata* sd = nullptr;
    dds_sample_info_t info;
    for (int i = 0; i < 1000 && dds_takecdr(reader, &sd, 1, &info, 0) <= 0; ++i) dds_sleepfor(DDS_MSECS(1));
    if (!sd) fuzz::fail("dds_sample", "no local sample to learn the sertype from");
    type = ddsi_sertype_ref(sd->type);
    ddsi_serdata_unref(sd);
    dds_delete(reader);
  }
  //! Deserialises `data` as a received sample; false if Cyclone refuses it.
  bool write(const uint8_t* data, std::size_t size) const {
    ddsrt_iovec_t iov;
    iov.iov_base = const_cast<uint8_t*>(data);
    iov.iov_len = static_cast<ddsrt_iov_len_t>(size);
    ddsi_serdata* sd = ddsi_serdata_from_ser_iov(type, SDK_DATA, 1, &iov, size);
    if (!sd) return false;
    return dds_writecdr(writer, sd) >= 0;  // takes the reference
  }
};

struct World {
  robot::CommConfig cfg;
  robot::DdsLink* link = nullptr;
  dds_entity_t pp = 0;
  RawWriter* velocity = nullptr;
  RawWriter* cmd_vel = nullptr;

  World() {
    ::setenv("CYCLONEDDS_URI", kCycloneXml, 1);
    cfg.domain = static_cast<int>(kDomain);
    link = new robot::DdsLink(cfg, "fuzzrobot");
    link->subscribe_leader_velocity("fuzzleader");
    link->subscribe_cmd_vel("fuzzrobot");
    pp = dds_create_participant(kDomain, nullptr, nullptr);
    check(pp, "create participant");
    geometry_msgs_msg_dds__TwistStamped_ ts{};
    ts.header.frame_id = const_cast<char*>("fuzzleader/base_link");
    velocity = new RawWriter(pp, &geometry_msgs_msg_dds__TwistStamped__desc,
                             "rt/fuzzleader/formation/velocity", &ts, "formation:ns=fuzzleader");
    geometry_msgs_msg_dds__Twist_ tw{};
    cmd_vel = new RawWriter(pp, &geometry_msgs_msg_dds__Twist__desc, "rt/fuzzrobot/cmd_vel", &tw, "");
    formation::Twist2 t;
    link->take_leader_velocity(t);  // the setup samples
    link->take_cmd_vel(t);
  }
};

void check_accepted(const robot::CommConfig& cfg, const formation::Twist2& t, const char* topic) {
  if (!(std::isfinite(t.v) && std::isfinite(t.omega) && std::fabs(t.v) <= cfg.max_incoming_v &&
        std::fabs(t.omega) <= cfg.max_incoming_omega))
    fuzz::fail("dds_sample", std::string(topic) + ": accepted v = " + std::to_string(t.v) +
                                 ", omega = " + std::to_string(t.omega));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1 || size > kMaxInput) return size > kMaxInput ? -1 : 0;
  // Never destroyed: libFuzzer exits without running destructors, and the replay's exit
  // must not race Cyclone's threads either.
  static World* w = new World();
  formation::Twist2 t;
  if (data[0] & 1) {
    if (w->cmd_vel->write(data + 1, size - 1) && w->link->take_cmd_vel(t))
      check_accepted(w->cfg, t, "cmd_vel");
  } else {
    std::vector<uint8_t> cdr(data + 1, data + size);
    if ((data[0] & 2) && cdr.size() >= 12) {
      // sec (int32) and nanosec (uint32) right after the encapsulation header, in the
      // byte order it names (00 01: little-endian, 00 00: big-endian).
      timespec ts{};
      clock_gettime(CLOCK_REALTIME, &ts);
      const bool le = cdr[1] & 1;
      const uint32_t v[2] = {static_cast<uint32_t>(ts.tv_sec), static_cast<uint32_t>(ts.tv_nsec)};
      for (int f = 0; f < 2; ++f)
        for (int b = 0; b < 4; ++b)
          cdr[4 + 4 * f + b] = static_cast<uint8_t>(v[f] >> (8 * (le ? b : 3 - b)));
    }
    if (w->velocity->write(cdr.data(), cdr.size()) && w->link->take_leader_velocity(t))
      check_accepted(w->cfg, t, "leader velocity");
  }
  return 0;
}
