// The recording's bytes, checked against the specifications by hand: CDR of ROS 2 messages
// (cdr.hpp, ros_msgs.hpp), the ros2msg schema text, and an MCAP file read back record by
// record (mcap_writer.hpp). tests/python/test_robot_mcap.py reads the robot's files with
// the mcap and rosbags packages as the independent check.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>
#include <zstd.h>

#include "RosMsgs.h"
#include "robot/cdr.hpp"
#include "robot/mcap_writer.hpp"
#include "robot/ros_msgs.hpp"

using robot::CdrWriter;
using robot::McapWriter;

namespace {

template <class T>
T le(const std::vector<uint8_t>& b, std::size_t at) {
  T v = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(static_cast<T>(b.at(at + i)) << (8 * i));
  return v;
}

std::vector<uint8_t> read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

struct Record {
  uint8_t op;
  std::size_t body, length;  // offset of the body, its length
};

//! Every record between the magics (MCAP spec: opcode u8, length u64, body).
std::vector<Record> records(const std::vector<uint8_t>& f, std::size_t from, std::size_t to) {
  std::vector<Record> out;
  std::size_t at = from;
  while (at < to) {
    const uint64_t len = le<uint64_t>(f, at + 1);
    out.push_back({f[at], at + 9, static_cast<std::size_t>(len)});
    at += 9 + len;
  }
  EXPECT_EQ(at, to);
  return out;
}

std::string temp_path(const char* name) {
  return ::testing::TempDir() + "/" + name + std::to_string(::getpid()) + ".mcap";
}

}  // namespace

TEST(Cdr, TwistStampedBytesAreRos2Cdr) {
  geometry_msgs_msg_dds__TwistStamped_ m{};
  m.header.stamp.sec = 7;
  m.header.stamp.nanosec = 9;
  char frame[] = "ab";
  m.header.frame_id = frame;
  m.twist.linear.x = 1.5;
  m.twist.angular.z = -2.0;
  CdrWriter w;
  robot::encode(m, w);
  const auto& b = w.data();
  // 4 header + sec 4 + nanosec 4 + len 4 + "ab\0" 3 = 19 -> pad to 20 (8-aligned from 4),
  // then six doubles.
  ASSERT_EQ(b.size(), 4u + 4 + 4 + 4 + 3 + 1 + 6 * 8);
  EXPECT_EQ(std::vector<uint8_t>(b.begin(), b.begin() + 4), (std::vector<uint8_t>{0, 1, 0, 0}));
  EXPECT_EQ(le<uint32_t>(b, 4), 7u);
  EXPECT_EQ(le<uint32_t>(b, 8), 9u);
  EXPECT_EQ(le<uint32_t>(b, 12), 3u);  // the length counts the NUL
  EXPECT_EQ(b[16], 'a');
  EXPECT_EQ(b[18], 0);
  EXPECT_EQ(b[19], 0);  // padding: the first double starts at 20 (16 from the data start)
  double x;
  std::memcpy(&x, b.data() + 20, 8);
  EXPECT_EQ(x, 1.5);
  std::memcpy(&x, b.data() + 20 + 5 * 8, 8);
  EXPECT_EQ(x, -2.0);
}

TEST(Cdr, DetectionAlignsAfterTheUint8) {
  formation_msgs_msg_dds__Detection_ d{};
  char frame[] = "";  // empty: length 1, the NUL alone
  d.header.frame_id = frame;
  d.camera = 3;
  d.id = -2;
  d.distance = 2.0;
  CdrWriter w;
  robot::encode(d, w);
  const auto& b = w.data();
  // header: 4 + 4 + len 4 + NUL 1 = data offset 13; camera at 13, id aligned to 16, then
  // the doubles at 20 -> 24 (data offsets), i.e. 28 in the buffer.
  EXPECT_EQ(b[4 + 13], 3);
  EXPECT_EQ(le<int32_t>(b, 4 + 16), -2);
  double dist;
  std::memcpy(&dist, b.data() + 4 + 24, 8);
  EXPECT_EQ(dist, 2.0);
  EXPECT_EQ(b.size(), 4u + 24 + 4 * 8);
}

TEST(Ros2Msg, SchemaListsDependenciesOnceInFirstUseOrder) {
  const std::string s = robot::ros2msg_schema("geometry_msgs/msg/TwistStamped");
  const std::string sep = std::string(80, '=') + "\nMSG: ";
  EXPECT_EQ(s.rfind("std_msgs/Header header\ngeometry_msgs/Twist twist\n", 0), 0u);
  const auto header = s.find(sep + "std_msgs/Header\n");
  const auto time = s.find(sep + "builtin_interfaces/Time\n");
  const auto twist = s.find(sep + "geometry_msgs/Twist\n");
  const auto vec = s.find(sep + "geometry_msgs/Vector3\n");
  ASSERT_NE(vec, std::string::npos);
  EXPECT_LT(header, time);
  EXPECT_LT(time, twist);
  EXPECT_LT(twist, vec);
  EXPECT_EQ(s.find(sep + "geometry_msgs/Vector3\n", vec + 1), std::string::npos);
  // formation_msgs come from python/formation/msg, comments and all.
  const std::string det = robot::ros2msg_schema("formation_msgs/msg/Detection");
  EXPECT_NE(det.find("float64 azimuth"), std::string::npos);
  EXPECT_NE(det.find("MSG: std_msgs/Header"), std::string::npos);
  EXPECT_THROW(robot::ros2msg_schema("geometry_msgs/msg/Nope"), std::invalid_argument);
}

TEST(McapWriter, FileReadsBackRecordByRecord) {
  const std::string path = temp_path("mcap_rw");
  std::remove(path.c_str());
  McapWriter w;
  McapWriter::Options opt;
  opt.chunk_bytes = 100;  // a chunk every two messages
  std::string err;
  ASSERT_TRUE(w.open(path, opt, err)) << err;
  EXPECT_FALSE(McapWriter().open(path, opt, err));  // never overwrites
  const uint16_t s = w.add_schema("geometry_msgs/msg/Twist", "ros2msg",
                                  robot::ros2msg_schema("geometry_msgs/msg/Twist"));
  const uint16_t c = w.add_channel(s, "/robot1/cmd_vel", "cdr");
  EXPECT_EQ(s, 1);
  EXPECT_EQ(c, 0);
  CdrWriter cdr;
  for (int i = 0; i < 5; ++i) {
    geometry_msgs_msg_dds__Twist_ t{};
    t.linear.x = i;
    robot::encode(t, cdr);
    ASSERT_TRUE(w.write(c, static_cast<uint32_t>(i), 1000 + i, 1000 + i, cdr.data().data(),
                        cdr.size()));
  }
  ASSERT_TRUE(w.close());
  const std::vector<uint8_t> f = read_file(path);
  const uint8_t magic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
  ASSERT_GT(f.size(), 16u);
  EXPECT_EQ(std::memcmp(f.data(), magic, 8), 0);
  EXPECT_EQ(std::memcmp(f.data() + f.size() - 8, magic, 8), 0);
  const auto recs = records(f, 8, f.size() - 8);
  std::string ops;
  for (const auto& r : recs) ops += static_cast<char>('0' + r.op);
  // Header, Schema, Channel, 3 x (Chunk, MessageIndex), DataEnd, summary: Schema, Channel,
  // Statistics, 3 ChunkIndexes, 4 SummaryOffsets, Footer (opcodes as digits from '0').
  const std::string want = std::string("134") + "67" + "67" + "67" + "?" + "34;" + "888" +
                           ">>>>" + "2";
  EXPECT_EQ(ops, want);
  // The first chunk: uncompressed size and CRC as stated, two messages inside.
  const Record& ch = recs[3];
  const uint64_t usize = le<uint64_t>(f, ch.body + 16);
  const uint32_t ucrc = le<uint32_t>(f, ch.body + 24);
  const uint32_t clen = le<uint32_t>(f, ch.body + 28);
  const std::string comp(f.begin() + ch.body + 32, f.begin() + ch.body + 32 + clen);
  EXPECT_EQ(comp, "zstd");
  const uint64_t rsize = le<uint64_t>(f, ch.body + 32 + clen);
  std::vector<uint8_t> plain(usize);
  ASSERT_EQ(ZSTD_decompress(plain.data(), plain.size(), f.data() + ch.body + 40 + clen, rsize),
            usize);
  EXPECT_EQ(robot::crc32(plain.data(), plain.size()), ucrc);
  const auto inner = records(plain, 0, plain.size());
  ASSERT_EQ(inner.size(), 2u);
  EXPECT_EQ(inner[1].op, 0x05);
  EXPECT_EQ(le<uint32_t>(plain, inner[1].body + 2), 1u);     // sequence
  EXPECT_EQ(le<uint64_t>(plain, inner[1].body + 6), 1001u);  // log_time
  // The footer: summary_start is the summary's first record (a Schema), and the CRC holds.
  const Record& footer = recs.back();
  const uint64_t summary_start = le<uint64_t>(f, footer.body);
  EXPECT_EQ(f[summary_start], 0x03);
  const uint32_t crc = le<uint32_t>(f, footer.body + 16);
  EXPECT_EQ(robot::crc32(f.data() + summary_start, footer.body + 16 - summary_start), crc);
  // Statistics: 5 messages, 3 chunks.
  for (const auto& r : recs)
    if (r.op == 0x0B) {
      EXPECT_EQ(le<uint64_t>(f, r.body), 5u);
      EXPECT_EQ(le<uint32_t>(f, r.body + 2 + 4 + 4 + 4 + 8), 3u);
    }
  std::remove(path.c_str());
}

TEST(McapWriter, UnclosedFileHasWholeRecordsOnly) {
  const std::string path = temp_path("mcap_cut");
  std::remove(path.c_str());
  std::vector<uint8_t> f;
  {
    McapWriter w;
    std::string err;
    ASSERT_TRUE(w.open(path, McapWriter::Options{}, err)) << err;
    const uint16_t c = w.add_channel(w.add_schema("x", "ros2msg", "uint8 a\n"), "/x", "cdr");
    const uint8_t data[5] = {0, 1, 0, 0, 42};
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(w.write(c, i, i, i, data, 5));
    ASSERT_TRUE(w.flush());
    ASSERT_TRUE(w.write(c, 3, 3, 3, data, 5));  // still in memory: not in the file
    f = read_file(path);                        // as a killed process would leave it
  }
  const auto recs = records(f, 8, f.size());
  ASSERT_EQ(recs.size(), 5u);  // Header, Schema, Channel, Chunk, MessageIndex
  EXPECT_EQ(recs[3].op, 0x06);
  EXPECT_EQ(recs[4].op, 0x07);
  std::remove(path.c_str());
}
