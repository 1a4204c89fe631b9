#include "robot/mcap_writer.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <fcntl.h>
#include <unistd.h>
#include <zstd.h>

namespace robot {

namespace {

// Record opcodes (MCAP specification, "Records").
enum Op : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

const uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

//! Little-endian field writer for record bodies.
struct Bytes {
  std::vector<uint8_t> b;
  void u8(uint8_t v) { b.push_back(v); }
  template <class T>
  void le(T v) {
    for (std::size_t i = 0; i < sizeof(T); ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void u16(uint16_t v) { le(v); }
  void u32(uint32_t v) { le(v); }
  void u64(uint64_t v) { le(v); }
  void raw(const void* p, std::size_t n) {
    const auto* c = static_cast<const uint8_t*>(p);
    b.insert(b.end(), c, c + n);
  }
  void str(const std::string& s) {  // uint32 length, then the bytes
    u32(static_cast<uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  //! A record: opcode, uint64 length of the body, the body.
  void record(uint8_t op, const Bytes& body) {
    u8(op);
    u64(body.b.size());
    raw(body.b.data(), body.b.size());
  }
};

uint32_t crc_table_entry(uint32_t i) {
  uint32_t c = i;
  for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
  return c;
}

}  // namespace

uint32_t crc32(const uint8_t* data, std::size_t n, uint32_t crc) noexcept {
  static const auto table = [] {
    std::vector<uint32_t> t(256);
    for (uint32_t i = 0; i < 256; ++i) t[i] = crc_table_entry(i);
    return t;
  }();
  crc = ~crc;
  for (std::size_t i = 0; i < n; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

void McapWriter::reset() {
  error_.clear();
  offset_ = 0;
  data_crc_ = 0;
  schemas_.clear();
  channels_.clear();
  chunk_.clear();
  chunk_msgs_.clear();
  chunk_start_ = chunk_end_ = 0;
  chunk_index_.clear();
  channel_counts_.clear();
  message_count_ = first_time_ = last_time_ = 0;
}

McapWriter::~McapWriter() {
  if (is_open()) close();
}

bool McapWriter::put(const std::vector<uint8_t>& bytes) {
  if (fd_ < 0) return false;
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error_ = std::string("write: ") + std::strerror(n < 0 ? errno : EIO);
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  data_crc_ = crc32(bytes.data(), bytes.size(), data_crc_);
  offset_ += bytes.size();
  return true;
}

bool McapWriter::open(const std::string& path, const Options& opt, std::string& error) {
  if (is_open()) close();
  reset();
  opt_ = opt;
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    error = path + ": " + std::strerror(errno);
    return false;
  }
  Bytes out;
  out.raw(kMagic, sizeof kMagic);
  Bytes h;
  h.str(opt_.profile);
  h.str("formation-robot");
  out.record(kHeader, h);
  if (!put(out.b)) {
    error = path + ": " + error_;
    ::close(fd_);
    fd_ = -1;
    return false;
  }
  return true;
}

std::vector<uint8_t> McapWriter::schema_record(uint16_t id) const {
  const Schema& s = schemas_[id - 1];
  Bytes body, out;
  body.u16(id);
  body.str(s.name);
  body.str(s.encoding);
  body.str(s.data);
  out.record(kSchema, body);
  return out.b;
}

std::vector<uint8_t> McapWriter::channel_record(uint16_t id) const {
  const Channel& c = channels_[id];
  Bytes body, out, meta;
  body.u16(id);
  body.u16(c.schema);
  body.str(c.topic);
  body.str(c.encoding);
  for (const auto& kv : c.metadata) {
    meta.str(kv.first);
    meta.str(kv.second);
  }
  body.u32(static_cast<uint32_t>(meta.b.size()));
  body.raw(meta.b.data(), meta.b.size());
  out.record(kChannel, body);
  return out.b;
}

uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                const std::string& data) {
  schemas_.push_back({name, encoding, data});
  const auto id = static_cast<uint16_t>(schemas_.size());
  return put(schema_record(id)) ? id : 0;
}

uint16_t McapWriter::add_channel(uint16_t schema_id, const std::string& topic,
                                 const std::string& message_encoding,
                                 const std::map<std::string, std::string>& metadata) {
  channels_.push_back({schema_id, topic, message_encoding, metadata});
  const auto id = static_cast<uint16_t>(channels_.size() - 1);
  return put(channel_record(id)) ? id : 0xFFFF;
}

bool McapWriter::write(uint16_t channel, uint32_t sequence, uint64_t log_time,
                       uint64_t publish_time, const uint8_t* data, std::size_t size) {
  if (!is_open() || channel >= channels_.size()) return false;
  if (chunk_.empty()) chunk_start_ = chunk_end_ = log_time;
  chunk_start_ = std::min(chunk_start_, log_time);
  chunk_end_ = std::max(chunk_end_, log_time);
  chunk_msgs_[channel].emplace_back(log_time, chunk_.size());
  Bytes r;
  r.u8(kMessage);
  r.u64(2 + 4 + 8 + 8 + size);
  r.u16(channel);
  r.u32(sequence);
  r.u64(log_time);
  r.u64(publish_time);
  chunk_.insert(chunk_.end(), r.b.begin(), r.b.end());
  chunk_.insert(chunk_.end(), data, data + size);
  if (message_count_ == 0) first_time_ = last_time_ = log_time;
  first_time_ = std::min(first_time_, log_time);
  last_time_ = std::max(last_time_, log_time);
  ++message_count_;
  ++channel_counts_[channel];
  return chunk_.size() < opt_.chunk_bytes || flush();
}

bool McapWriter::flush() {
  if (!is_open()) return false;
  if (chunk_.empty()) return true;
  ChunkIndex ci{};
  ci.start_time = chunk_start_;
  ci.end_time = chunk_end_;
  ci.chunk_offset = offset_;
  ci.uncompressed_size = chunk_.size();
  std::vector<uint8_t> packed;
  const uint8_t* records = chunk_.data();
  std::size_t records_size = chunk_.size();
  if (opt_.compress) {
    packed.resize(ZSTD_compressBound(chunk_.size()));
    const std::size_t n =
        ZSTD_compress(packed.data(), packed.size(), chunk_.data(), chunk_.size(), opt_.zstd_level);
    if (!ZSTD_isError(n)) {
      packed.resize(n);
      records = packed.data();
      records_size = n;
      ci.compression = "zstd";
    }
  }
  ci.compressed_size = records_size;
  Bytes body, out;
  body.u64(ci.start_time);
  body.u64(ci.end_time);
  body.u64(chunk_.size());
  body.u32(crc32(chunk_.data(), chunk_.size()));
  body.str(ci.compression);
  body.u64(records_size);
  body.raw(records, records_size);
  out.record(kChunk, body);
  ci.chunk_length = out.b.size();
  // Its message indexes right after it, in the same write: the chunk is whole with them.
  for (const auto& kv : chunk_msgs_) {
    ci.index_offsets[kv.first] = offset_ + out.b.size();
    Bytes mi;
    mi.u16(kv.first);
    mi.u32(static_cast<uint32_t>(kv.second.size() * 16));
    for (const auto& e : kv.second) {
      mi.u64(e.first);
      mi.u64(e.second);
    }
    out.record(kMessageIndex, mi);
  }
  ci.index_length = offset_ + out.b.size() - ci.chunk_offset - ci.chunk_length;
  chunk_.clear();
  chunk_msgs_.clear();
  if (!put(out.b)) return false;
  chunk_index_.push_back(std::move(ci));
  return true;
}

std::vector<uint8_t> McapWriter::summary(uint64_t summary_start) const {
  Bytes out;
  struct Group { uint8_t op; uint64_t start, length; };
  std::vector<Group> groups;
  auto group = [&](uint8_t op, auto&& emit) {
    const uint64_t start = summary_start + out.b.size();
    emit();
    if (summary_start + out.b.size() > start)
      groups.push_back({op, start, summary_start + out.b.size() - start});
  };
  group(kSchema, [&] {
    for (std::size_t i = 0; i < schemas_.size(); ++i) {
      const auto r = schema_record(static_cast<uint16_t>(i + 1));
      out.raw(r.data(), r.size());
    }
  });
  group(kChannel, [&] {
    for (std::size_t i = 0; i < channels_.size(); ++i) {
      const auto r = channel_record(static_cast<uint16_t>(i));
      out.raw(r.data(), r.size());
    }
  });
  group(kStatistics, [&] {
    Bytes s, counts;
    s.u64(message_count_);
    s.u16(static_cast<uint16_t>(schemas_.size()));
    s.u32(static_cast<uint32_t>(channels_.size()));
    s.u32(0);  // attachments
    s.u32(0);  // metadata
    s.u32(static_cast<uint32_t>(chunk_index_.size()));
    s.u64(first_time_);
    s.u64(last_time_);
    for (const auto& kv : channel_counts_) {
      counts.u16(kv.first);
      counts.u64(kv.second);
    }
    s.u32(static_cast<uint32_t>(counts.b.size()));
    s.raw(counts.b.data(), counts.b.size());
    out.record(kStatistics, s);
  });
  group(kChunkIndex, [&] {
    for (const auto& ci : chunk_index_) {
      Bytes c, offs;
      c.u64(ci.start_time);
      c.u64(ci.end_time);
      c.u64(ci.chunk_offset);
      c.u64(ci.chunk_length);
      for (const auto& kv : ci.index_offsets) {
        offs.u16(kv.first);
        offs.u64(kv.second);
      }
      c.u32(static_cast<uint32_t>(offs.b.size()));
      c.raw(offs.b.data(), offs.b.size());
      c.u64(ci.index_length);
      c.str(ci.compression);
      c.u64(ci.compressed_size);
      c.u64(ci.uncompressed_size);
      out.record(kChunkIndex, c);
    }
  });
  const uint64_t offsets_start = summary_start + out.b.size();
  for (const auto& g : groups) {
    Bytes so;
    so.u8(g.op);
    so.u64(g.start);
    so.u64(g.length);
    out.record(kSummaryOffset, so);
  }
  // Footer: summary_start, summary_offset_start, then the CRC of everything from the
  // summary's start through summary_offset_start (the footer's opcode and length included).
  out.u8(kFooter);
  out.u64(8 + 8 + 4);
  out.u64(summary_start);
  out.u64(offsets_start);
  out.u32(crc32(out.b.data(), out.b.size()));
  out.raw(kMagic, sizeof kMagic);
  return out.b;
}

bool McapWriter::close() {
  if (!is_open()) return false;
  bool ok = flush();
  Bytes de, out;
  de.u32(data_crc_);
  out.record(kDataEnd, de);
  ok = put(out.b) && ok;
  ok = ok && put(summary(offset_));
  ::close(fd_);
  fd_ = -1;
  return ok;
}

}  // namespace robot
