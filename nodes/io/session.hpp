// cathflow/nodes/io/session.hpp — recording sessions: the on-disk format io.Recorder writes and
// io.Replayer reads, usable on its own (tests, tools, a future fuzzer).
//
// A session is a folder:
//   <session>/session.json         index: streams, types, record counts, first/last timestamp,
//                                  bytes; written atomically, rebuildable by scanning the streams
//   <session>/<stream>.cfstream    one append-only file per stream
//
// Stream file = 16-byte header, then records:
//   header:  "CFSTREAM" | u32 format version (1) | u32 CRC-32 of the previous 12 bytes
//   record:  "CFR1" | u32 body length L | u32 CRC-32 over (the 4 length bytes + body) | body
//   body:    i64 timestamp_ns | u64 seq | u64 set id | i32 set index | i32 set size |
//            u32 codec version | u32 type-name length | type name | payload (the rest)
// All integers little-endian. A record is written with one write(2), so killing the writer
// (kill -9) loses at most the record being written; reopening a stream for append scans it,
// reports how many records were recovered and truncates a torn tail. Records that fail their CRC
// or are cut short in the middle of a file are reported and skipped (the reader resynchronises
// on the next "CFR1" whose record checks out) — never a crash.
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/graph/message.hpp"
#include "core/graph/node.hpp"

namespace cathflow::io {

inline constexpr std::uint32_t kStreamFormatVersion = 1;
inline constexpr std::size_t kStreamHeaderBytes = 16;
inline constexpr std::size_t kRecordFrameBytes = 12;       // marker, length, CRC
inline constexpr std::uint32_t kMaxRecordBody = 1u << 30;  // 1 GiB: larger lengths are corrupt
inline constexpr const char* kStreamExtension = ".cfstream";
inline constexpr const char* kIndexFile = "session.json";

std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc = 0);

/// One recorded message.
struct StreamRecord {
  std::int64_t timestamp_ns = 0;
  std::uint64_t seq = 0;
  SetInfo set;
  std::string type;  // port type name
  std::uint32_t codec_version = 1;
  std::vector<std::uint8_t> payload;  // the codec's bytes
};

/// The 16-byte stream header.
std::vector<std::uint8_t> stream_header();
/// Appends one framed record to `out`.
void frame_record(const StreamRecord& r, std::vector<std::uint8_t>& out);

/// A problem found while reading: where and what.
struct StreamProblem {
  std::uint64_t offset = 0;
  std::string what;
};

/// What a scan of a stream found.
struct ScanResult {
  bool header_ok = false;
  std::uint64_t records = 0;        // valid records
  std::uint64_t corrupt = 0;        // damaged regions skipped (bad CRC, impossible length, garbage)
  std::uint64_t skipped_bytes = 0;  // bytes in those regions
  std::uint64_t valid_end = 0;      // offset just after the last valid record (or the header)
  std::uint64_t torn_bytes = 0;     // bytes after valid_end that hold no complete valid record
  std::uint64_t total_bytes = 0;
  std::vector<std::string> types;  // distinct port types, in order of appearance
  std::optional<std::int64_t> first_timestamp_ns, last_timestamp_ns;
  std::uint64_t max_seq = 0, max_set_id = 0;
  std::vector<StreamProblem> problems;  // at most the first 100
};

using RecordCallback = std::function<void(const StreamRecord&, std::uint64_t offset)>;

/// Parses a whole stream file held in memory (header included). Calls `on_record` for each valid
/// record. Never throws on malformed data: damage is counted and described in the result.
ScanResult scan_stream_buffer(std::span<const std::uint8_t> data,
                              const RecordCallback& on_record = {});

/// Reads a stream file record by record with bounded memory (one record plus a read window).
class StreamReader {
 public:
  /// Throws std::runtime_error naming the file when it cannot be opened or its header is wrong.
  explicit StreamReader(std::filesystem::path file);
  /// Reads a stream held in memory (header included).
  explicit StreamReader(std::vector<std::uint8_t> data);
  ~StreamReader();
  StreamReader(const StreamReader&) = delete;
  StreamReader& operator=(const StreamReader&) = delete;

  /// The next valid record, or nullptr at the end (damaged regions are skipped and counted). The
  /// record is the reader's own, reused (its buffers too) by the next call.
  const StreamRecord* next();
  /// Starts again after the header (keeps the counts of what was found).
  void rewind();
  /// The offset of the record next() returned last.
  std::uint64_t last_offset() const { return last_offset_; }
  const ScanResult& scan() const { return scan_; }
  const std::filesystem::path& file() const { return file_; }

 private:
  bool fill(std::size_t want);  // makes `want` bytes available at pos_, false at EOF
  std::filesystem::path file_;
  std::FILE* f_ = nullptr;
  std::vector<std::uint8_t> buf_;
  std::size_t pos_ = 0;           // in buf_
  std::uint64_t buf_offset_ = 0;  // file offset of buf_[0]
  bool eof_ = false;
  std::uint64_t last_offset_ = 0;
  ScanResult scan_;
  StreamRecord rec_;
};

/// Scans a stream file (bounded memory). Throws std::runtime_error when it cannot be read.
ScanResult scan_stream_file(const std::filesystem::path& file,
                            const RecordCallback& on_record = {});

/// One stream in the session index.
struct StreamInfo {
  std::string name;
  std::string file;  // relative to the session folder
  std::vector<std::string> types;
  std::uint64_t records = 0;
  std::optional<std::int64_t> first_timestamp_ns, last_timestamp_ns;
  std::uint64_t bytes = 0;  // file size the counts refer to
  std::uint64_t corrupt = 0;
  std::uint64_t max_seq = 0, max_set_id = 0;
};

struct SessionIndex {
  std::map<std::string, StreamInfo> streams;
  json to_json() const;
  /// Throws std::runtime_error naming the field on malformed JSON.
  static SessionIndex from_json(const json& j);
};

/// True for names usable as stream names (file names): [A-Za-z0-9_.-], not starting with '.'.
bool valid_stream_name(const std::string& name);
std::filesystem::path stream_path(const std::filesystem::path& session, const std::string& stream);
StreamInfo info_from_scan(const std::string& name, const ScanResult& s);

/// Rebuilds the index by scanning every *.cfstream file of the session folder.
SessionIndex rebuild_session_index(const std::filesystem::path& session);
/// Reads session.json; a stream whose file size differs from the index (the writer was killed),
/// a stream file missing from the index, or a missing or unreadable index gets rescanned.
/// `rebuilt` (optional) receives how many streams had to be rescanned (or -1 when the whole index
/// was missing or unreadable).
SessionIndex load_session_index(const std::filesystem::path& session, int* rebuilt = nullptr);
/// Writes session.json atomically (temporary file in the folder, then rename).
void write_session_index(const std::filesystem::path& session, const SessionIndex& index);

enum class FlushPolicy {
  Write,     // each record handed to the OS in one write(2): survives kill -9
  Fsync,     // each record also fsync'ed: survives power loss (slow)
  Buffered,  // records gathered in a 1 MiB buffer: fastest, a kill loses the buffer
};
enum class OpenMode {
  New,        // the stream must not have records yet
  Append,     // keep what is there (a torn tail is truncated first)
  Overwrite,  // start the stream afresh
};

/// What reopening an existing stream found.
struct RecoveryReport {
  bool existed = false;
  std::uint64_t recovered = 0;        // valid records kept
  std::uint64_t corrupt = 0;          // damaged regions left in place (readers skip them)
  std::uint64_t truncated_bytes = 0;  // torn tail cut off
  std::string summary() const;
};

/// Appends records to one stream file.
class StreamWriter {
 public:
  /// Throws std::runtime_error naming the file on I/O errors or when OpenMode::New finds records.
  StreamWriter(std::filesystem::path file, std::string name, OpenMode mode, FlushPolicy flush);
  ~StreamWriter();
  StreamWriter(const StreamWriter&) = delete;
  StreamWriter& operator=(const StreamWriter&) = delete;

  void append(const StreamRecord& r);
  void flush();  // hands buffered records to the OS (and fsyncs with FlushPolicy::Fsync)
  void close();
  const RecoveryReport& recovery() const { return recovery_; }
  /// Counts of everything in the file so far (recovered plus appended).
  const StreamInfo& info() const { return info_; }

 private:
  void write_all(const std::uint8_t* p, std::size_t n);
  std::filesystem::path file_;
  int fd_ = -1;
  FlushPolicy flush_;
  std::vector<std::uint8_t> pending_;
  std::vector<std::uint8_t> scratch_;
  RecoveryReport recovery_;
  StreamInfo info_;
};

/// A session open for recording in this process, shared by every Recorder writing to the same
/// folder (one stream each); keeps session.json up to date for all of them.
class SessionWriter {
 public:
  /// The process-wide writer of a folder (created on first use, the folder too).
  static std::shared_ptr<SessionWriter> open(const std::filesystem::path& folder);
  ~SessionWriter();

  /// Opens a stream; throws when this process already writes a stream of that name there.
  StreamWriter& open_stream(const std::string& name, OpenMode mode, FlushPolicy flush);
  void append(const std::string& name, const StreamRecord& r);
  /// Flushes the stream and drops it from this session (the file stays).
  void close_stream(const std::string& name);
  /// Writes session.json: streams open here from their live counts, others from the old index
  /// (rescanned when their file changed).
  void write_index();
  const std::filesystem::path& folder() const { return folder_; }

 private:
  explicit SessionWriter(std::filesystem::path folder);
  std::filesystem::path folder_;
  std::mutex mutex_;
  std::map<std::string, std::unique_ptr<StreamWriter>> streams_;
  std::map<std::string, StreamInfo> closed_;  // closed here during this process's life
};

}  // namespace cathflow::io
