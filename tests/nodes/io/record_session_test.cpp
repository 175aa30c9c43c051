// Session format (nodes/io/session.hpp): writing and scanning streams, the index and its rebuild,
// damaged records (bad CRC, impossible or overlong lengths, garbage, torn tails, random mutations)
// reported and skipped, and crash recovery: a child process recording in a loop is killed with
// SIGKILL, then the stream is reopened.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <fstream>
#include <random>
#include <thread>

#include "core/graph/codec.hpp"
#include "nodes/io/session.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::io;
namespace fs = std::filesystem;

namespace {

StreamRecord int_record(std::uint64_t i) {
  StreamRecord r;
  r.timestamp_ns = static_cast<std::int64_t>(i) * 10'000'000;
  r.seq = i;
  r.set = SetInfo{3, static_cast<std::int32_t>(i), 1000};
  r.type = "Int";
  r.payload = encode_payload(make_message<std::int64_t>(std::make_shared<const std::int64_t>(
                                 static_cast<std::int64_t>(i) * 7)),
                             &r.codec_version);
  return r;
}

/// A deterministic String record whose size varies (so kills land inside large writes too).
StreamRecord text_record(std::uint64_t i) {
  StreamRecord r;
  r.timestamp_ns = static_cast<std::int64_t>(i) * 1'000'000;
  r.seq = i;
  r.type = "String";
  const std::size_t len = 16 + (i * 7919) % 200'000;
  std::string s(len, static_cast<char>('a' + i % 26));
  s.replace(0, std::to_string(i).size(), std::to_string(i));
  r.payload = encode_payload(make_message<std::string>(std::make_shared<const std::string>(s)),
                             &r.codec_version);
  return r;
}

std::vector<std::uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void write_bytes(const fs::path& p, const std::vector<std::uint8_t>& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

/// A buffer with records 0..n-1 and the offset of each record.
std::vector<std::uint8_t> make_stream(std::uint64_t n, std::vector<std::size_t>* offsets) {
  std::vector<std::uint8_t> b = stream_header();
  for (std::uint64_t i = 0; i < n; ++i) {
    if (offsets) offsets->push_back(b.size());
    frame_record(int_record(i), b);
  }
  return b;
}

std::vector<std::uint64_t> seqs_of(std::span<const std::uint8_t> b, ScanResult* out = nullptr) {
  std::vector<std::uint64_t> seqs;
  ScanResult s = scan_stream_buffer(b, [&](const StreamRecord& r, std::uint64_t) {
    seqs.push_back(r.seq);
    // Every record handed out decodes.
    REQUIRE(*decode_payload(r.type, r.codec_version, r.payload).as<std::int64_t>() ==
            static_cast<std::int64_t>(r.seq) * 7);
  });
  if (out) *out = s;
  return seqs;
}

std::string problems_text(const ScanResult& s) {
  std::string t;
  for (const auto& p : s.problems) {
    // Appended piece by piece: GCC 12 warns (-Wrestrict, a false positive) on "@" + string&&.
    t += '@';
    t += std::to_string(p.offset);
    t += ": " + p.what + "\n";
  }
  return t;
}

}  // namespace

TEST_CASE("a session records streams and indexes them; the index can be rebuilt", "[record]") {
  const fs::path dir = test::temp_dir("record_session_basic");
  {
    auto session = SessionWriter::open(dir);
    session->open_stream("ecg", OpenMode::New, FlushPolicy::Write);
    session->open_stream("frames", OpenMode::New, FlushPolicy::Buffered);
    for (std::uint64_t i = 0; i < 50; ++i) session->append("ecg", int_record(i));
    for (std::uint64_t i = 0; i < 5; ++i) session->append("frames", text_record(i));
    session->close_stream("ecg");
    session->close_stream("frames");
    session->write_index();
  }
  int rebuilt = 99;
  SessionIndex idx = load_session_index(dir, &rebuilt);
  REQUIRE(rebuilt == 0);  // session.json matched the files
  REQUIRE(idx.streams.size() == 2);
  const StreamInfo& ecg = idx.streams.at("ecg");
  REQUIRE(ecg.records == 50);
  REQUIRE(ecg.types == std::vector<std::string>{"Int"});
  REQUIRE(ecg.first_timestamp_ns == 0);
  REQUIRE(ecg.last_timestamp_ns == 490'000'000);
  REQUIRE(ecg.bytes == fs::file_size(dir / "ecg.cfstream"));
  REQUIRE(idx.streams.at("frames").records == 5);
  REQUIRE(idx.streams.at("frames").types == std::vector<std::string>{"String"});

  // The index equals a rebuild from the stream files, and comes back when lost or damaged.
  REQUIRE(rebuild_session_index(dir).to_json() == idx.to_json());
  fs::remove(dir / "session.json");
  REQUIRE(load_session_index(dir, &rebuilt).to_json() == idx.to_json());
  REQUIRE(rebuilt == -1);
  write_bytes(dir / "session.json", {'{', '"', 'x'});
  REQUIRE(load_session_index(dir, &rebuilt).to_json() == idx.to_json());
  REQUIRE(rebuilt == -1);

  // Reopening: `new` refuses a stream with records, `append` keeps them, `overwrite` drops them.
  REQUIRE_THROWS_WITH(StreamWriter(dir / "ecg.cfstream", "ecg", OpenMode::New, FlushPolicy::Write),
                      Catch::Contains("already has 50 records") && Catch::Contains("ecg.cfstream"));
  {
    StreamWriter w(dir / "ecg.cfstream", "ecg", OpenMode::Append, FlushPolicy::Write);
    REQUIRE(w.recovery().recovered == 50);
    REQUIRE(w.recovery().truncated_bytes == 0);
    w.append(int_record(50));
  }
  REQUIRE(scan_stream_file(dir / "ecg.cfstream").records == 51);
  { StreamWriter w(dir / "ecg.cfstream", "ecg", OpenMode::Overwrite, FlushPolicy::Write); }
  REQUIRE(scan_stream_file(dir / "ecg.cfstream").records == 0);
  // Bad stream names and foreign files are refused with the reason.
  REQUIRE_THROWS_WITH(stream_path(dir, "../x"), Catch::Contains("not valid"));
  write_bytes(dir / "other.cfstream", std::vector<std::uint8_t>(100, 'z'));
  REQUIRE_THROWS_WITH(
      StreamWriter(dir / "other.cfstream", "other", OpenMode::Append, FlushPolicy::Write),
      Catch::Contains("not a cathflow stream"));
  auto session = SessionWriter::open(dir);
  session->open_stream("dup", OpenMode::New, FlushPolicy::Write);
  REQUIRE_THROWS_WITH(session->open_stream("dup", OpenMode::New, FlushPolicy::Write),
                      Catch::Contains("already being recorded"));
}

TEST_CASE("damaged records are reported and skipped, never a crash", "[record]") {
  std::vector<std::size_t> off;
  const std::vector<std::uint8_t> good = make_stream(10, &off);
  ScanResult s;
  REQUIRE(seqs_of(good, &s).size() == 10);
  REQUIRE(s.corrupt == 0);
  REQUIRE(s.torn_bytes == 0);
  REQUIRE(s.valid_end == good.size());

  SECTION("bad CRC: a flipped payload byte") {
    auto b = good;
    b[off[4] + 60] ^= 0x10;
    const auto seqs = seqs_of(b, &s);
    INFO(problems_text(s));
    REQUIRE(seqs == std::vector<std::uint64_t>{0, 1, 2, 3, 5, 6, 7, 8, 9});
    REQUIRE(s.corrupt == 1);
    REQUIRE(s.problems.at(0).offset == off[4]);
    REQUIRE_THAT(s.problems.at(0).what, Catch::Contains("CRC mismatch"));
  }
  SECTION("an impossible length") {
    auto b = good;
    b[off[2] + 7] = 0x7f;  // length > 1 GiB
    const auto seqs = seqs_of(b, &s);
    INFO(problems_text(s));
    REQUIRE(seqs.size() == 9);
    REQUIRE(s.corrupt == 1);
    REQUIRE_THAT(s.problems.at(0).what, Catch::Contains("impossible record length"));
  }
  SECTION("a length running past the end of the file, in the middle") {
    auto b = good;
    b[off[3] + 6] = 0x10;  // ~1 MiB: longer than the file
    const auto seqs = seqs_of(b, &s);
    INFO(problems_text(s));
    REQUIRE(seqs == std::vector<std::uint64_t>{0, 1, 2, 4, 5, 6, 7, 8, 9});
    REQUIRE(s.corrupt == 1);
    REQUIRE_THAT(s.problems.at(0).what, Catch::Contains("past the end"));
  }
  SECTION("garbage between records, including a false marker") {
    auto b = good;
    std::vector<std::uint8_t> junk = {'x', 'C', 'F', 'R', '1', 0xff, 0, 0, 0, 1, 2, 3, 4, 5};
    b.insert(b.begin() + static_cast<std::ptrdiff_t>(off[6]), junk.begin(), junk.end());
    const auto seqs = seqs_of(b, &s);
    INFO(problems_text(s));
    REQUIRE(seqs.size() == 10);
    REQUIRE(s.corrupt == 1);
    REQUIRE(s.skipped_bytes == junk.size());
  }
  SECTION("a truncated last record is a torn tail") {
    for (std::size_t cut : {std::size_t{1}, std::size_t{5}, std::size_t{12}, std::size_t{30}}) {
      std::vector<std::uint8_t> b(good.begin(),
                                  good.begin() + static_cast<std::ptrdiff_t>(off[9] + cut));
      const auto seqs = seqs_of(b, &s);
      REQUIRE(seqs.size() == 9);
      REQUIRE(s.corrupt == 0);
      REQUIRE(s.torn_bytes == cut);
      REQUIRE(s.valid_end == off[9]);
      REQUIRE_THAT(s.problems.at(0).what, Catch::Contains("torn tail"));
    }
  }
  SECTION("a damaged header") {
    auto b = good;
    b[2] = 'X';
    const auto seqs = seqs_of(b, &s);
    REQUIRE_FALSE(s.header_ok);
    REQUIRE(seqs.size() == 10);  // the records themselves are still found
    REQUIRE(scan_stream_buffer({}).header_ok == false);
  }
  SECTION("random damage: records found are intact, nothing else happens") {
    std::mt19937 rng(7);
    for (int trial = 0; trial < 400; ++trial) {
      auto b = good;
      const int kind = trial % 4;
      const int n = 1 + static_cast<int>(rng() % 8);
      for (int k = 0; k < n; ++k) {
        const std::size_t at = rng() % b.size();
        if (kind == 0) b[at] = static_cast<std::uint8_t>(rng());
        if (kind == 1) b.erase(b.begin() + static_cast<std::ptrdiff_t>(at));
        if (kind == 2)
          b.insert(b.begin() + static_cast<std::ptrdiff_t>(at), static_cast<std::uint8_t>(rng()));
        if (kind == 3) b.resize(at);
        if (b.empty()) break;
      }
      const auto seqs = seqs_of(b, &s);  // decodes each record it gets
      REQUIRE(seqs.size() <= 10);
      REQUIRE(std::is_sorted(seqs.begin(), seqs.end()));
    }
  }
}

TEST_CASE("reopening a stream with a torn tail truncates it and reports the recovered records",
          "[record]") {
  const fs::path dir = test::temp_dir("record_session_torn");
  std::vector<std::size_t> off;
  auto b = make_stream(20, &off);
  b.resize(off[19] + 17);  // the writer died inside record 19
  write_bytes(dir / "s.cfstream", b);
  {
    StreamWriter w(dir / "s.cfstream", "s", OpenMode::Append, FlushPolicy::Write);
    REQUIRE(w.recovery().recovered == 19);
    REQUIRE(w.recovery().truncated_bytes == 17);
    REQUIRE_THAT(w.recovery().summary(),
                 Catch::Contains("recovered 19 records") && Catch::Contains("17 bytes"));
    w.append(int_record(19));
  }
  ScanResult s;
  const auto seqs = seqs_of(read_bytes(dir / "s.cfstream"), &s);
  REQUIRE(seqs.size() == 20);
  REQUIRE(s.torn_bytes == 0);
  REQUIRE(s.corrupt == 0);
}

TEST_CASE("crash recovery: kill -9 a child recording in a loop, then reopen", "[record]") {
  const fs::path dir = test::temp_dir("record_session_crash");
  int acks[2];
  REQUIRE(pipe(acks) == 0);
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    // The child: record records 0, 1, 2 ... for ever, acknowledging each one once append() has
    // returned, and rewriting the index every 25 records up to 200 (so it is stale at the kill).
    close(acks[0]);
    try {
      auto session = SessionWriter::open(dir);
      session->open_stream("loop", OpenMode::New, FlushPolicy::Write);
      for (std::uint64_t i = 0;; ++i) {
        session->append("loop", text_record(i));
        if (i % 25 == 0 && i < 200) session->write_index();
        const std::uint64_t done = i + 1;
        if (write(acks[1], &done, sizeof done) != sizeof done) _exit(3);
      }
    } catch (...) {
      _exit(2);
    }
  }
  close(acks[1]);
  // Wait until the child has recorded a few hundred records, then kill it mid-recording.
  std::uint64_t acked = 0, v = 0;
  while (acked < 300 && read(acks[0], &v, sizeof v) == sizeof v) acked = v;
  REQUIRE(acked >= 300);
  REQUIRE(kill(child, SIGKILL) == 0);
  int status = 0;
  REQUIRE(waitpid(child, &status, 0) == child);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGKILL);
  while (read(acks[0], &v, sizeof v) == sizeof v) acked = v;  // acks sent before the kill
  close(acks[0]);

  // The index is stale (written every 25 records): loading it rescans the changed stream.
  int rebuilt = 0;
  const SessionIndex idx = load_session_index(dir, &rebuilt);
  REQUIRE(rebuilt == 1);
  const std::uint64_t on_disk = idx.streams.at("loop").records;
  INFO("acknowledged " << acked << ", complete on disk " << on_disk);
  // Every acknowledged record survived; at most the one being written when killed is lost
  // (it may also have completed without its acknowledgement).
  REQUIRE(on_disk >= acked);
  REQUIRE(on_disk <= acked + 1);

  StreamWriter w(dir / "loop.cfstream", "loop", OpenMode::Append, FlushPolicy::Write);
  REQUIRE(w.recovery().existed);
  REQUIRE(w.recovery().recovered == on_disk);
  REQUIRE(w.recovery().corrupt == 0);
  w.close();
  // What is left is records 0 .. on_disk-1, intact and in order, with no torn tail.
  std::uint64_t expect = 0;
  const ScanResult s =
      scan_stream_file(dir / "loop.cfstream", [&](const StreamRecord& r, std::uint64_t) {
        REQUIRE(r.seq == expect);
        REQUIRE(r.payload == text_record(expect).payload);
        ++expect;
      });
  REQUIRE(s.records == on_disk);
  REQUIRE(s.torn_bytes == 0);
  REQUIRE(s.valid_end == fs::file_size(dir / "loop.cfstream"));
  // And the rebuilt index agrees.
  REQUIRE(rebuild_session_index(dir).streams.at("loop").records == on_disk);
}
