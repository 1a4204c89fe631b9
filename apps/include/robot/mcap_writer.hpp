#pragma once
//! @file mcap_writer.hpp
//! A small MCAP writer (https://mcap.dev/spec, version 0 of the format: magic
//! 0x89 "MCAP0\r\n"), enough for ROS 2 recordings: Header, Schema, Channel, Message records
//! inside zstd-compressed Chunks, each Chunk followed by its MessageIndex records; at close
//! DataEnd (with the data section's CRC-32), a summary (Schemas, Channels, Statistics,
//! ChunkIndexes, SummaryOffsets) and the Footer with the summary's CRC-32.
//!
//! Every record reaches the file whole, with one write(2) per chunk: a process killed at
//! any moment leaves a file whose records up to the last complete chunk are readable
//! by a reader that scans from the start (the summary is then missing). Not thread-safe:
//! one thread owns a writer.

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace robot {

//! CRC-32 (ISO-HDLC, the one of zlib and MCAP), continuing from `crc` (0 to start).
uint32_t crc32(const uint8_t* data, std::size_t n, uint32_t crc = 0) noexcept;

class McapWriter {
 public:
  struct Options {
    std::string profile = "ros2";         //!< Header.profile
    std::size_t chunk_bytes = 256 * 1024;  //!< [B] uncompressed chunk size that closes a chunk
    bool compress = true;                 //!< zstd chunks (false: uncompressed)
    int zstd_level = 3;                   //!< zstd's default level: fast, about 4x on CDR
  };

  McapWriter() = default;
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  //! Creates `path` (it must not exist) and writes the magic and the Header record.
  //! False with `error` set if the file cannot be created or written.
  bool open(const std::string& path, const Options& opt, std::string& error);
  bool is_open() const noexcept { return fd_ >= 0; }

  //! Schema record, written at once. Returns its id (1, 2, ...), 0 on a write error.
  uint16_t add_schema(const std::string& name, const std::string& encoding,
                      const std::string& data);
  //! Channel record, written at once. Returns its id (0, 1, ...), 0xFFFF on a write error.
  uint16_t add_channel(uint16_t schema_id, const std::string& topic,
                       const std::string& message_encoding,
                       const std::map<std::string, std::string>& metadata = {});
  //! Appends a Message record to the open chunk; the chunk is written when it reaches
  //! Options::chunk_bytes. Times [ns] since the Unix epoch. False on a write error.
  bool write(uint16_t channel, uint32_t sequence, uint64_t log_time, uint64_t publish_time,
             const uint8_t* data, std::size_t size);
  //! Writes the open chunk (if any) and its message indexes. False on a write error.
  bool flush();
  //! flush(), DataEnd, the summary, the Footer and the closing magic; closes the file.
  //! False if anything failed (the file is closed anyway).
  bool close();

  //! [B] written to the file so far, plus the open chunk's uncompressed records.
  uint64_t bytes() const noexcept { return offset_ + chunk_.size(); }
  uint64_t messages() const noexcept { return message_count_; }
  uint32_t chunks() const noexcept { return static_cast<uint32_t>(chunk_index_.size()); }
  const std::string& error() const noexcept { return error_; }

 private:
  struct ChunkIndex {
    uint64_t start_time, end_time, chunk_offset, chunk_length;
    std::map<uint16_t, uint64_t> index_offsets;
    uint64_t index_length;
    std::string compression;
    uint64_t compressed_size, uncompressed_size;
  };
  void reset();  // every member but fd_ and opt_ to its start
  bool put(const std::vector<uint8_t>& bytes);  // one write(2) loop, CRC and offset kept
  std::vector<uint8_t> schema_record(uint16_t id) const;
  std::vector<uint8_t> channel_record(uint16_t id) const;
  std::vector<uint8_t> summary(uint64_t summary_start) const;

  int fd_ = -1;
  Options opt_;
  std::string error_;
  uint64_t offset_ = 0;      // [B] written
  uint32_t data_crc_ = 0;    // CRC-32 of every byte written so far
  struct Schema { std::string name, encoding, data; };
  struct Channel {
    uint16_t schema;
    std::string topic, encoding;
    std::map<std::string, std::string> metadata;
  };
  std::vector<Schema> schemas_;    // id = index + 1
  std::vector<Channel> channels_;  // id = index
  std::vector<uint8_t> chunk_;     // the open chunk's records, uncompressed
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_msgs_;  // (time, offset)
  uint64_t chunk_start_ = 0, chunk_end_ = 0;
  std::vector<ChunkIndex> chunk_index_;
  std::map<uint16_t, uint64_t> channel_counts_;
  uint64_t message_count_ = 0, first_time_ = 0, last_time_ = 0;
};

}  // namespace robot
