// tests/nodes/devices/frame_ring_test.cpp — the shared-memory frame ring across processes: a
// forked producer writes frames as fast as it can into a small ring while this process reads;
// every pixel of every frame read is checked against its frame number, so a torn frame (pixels
// of two frames) would be caught. Also: producer killed -> devices.FrameGrabberShm reports it
// gone within 200 ms (on_producer_gone = fail; the default waits for a restart, see
// tests/reliability/frame_producer_restart_test.cpp); producer stopped -> stalled; corrupt
// headers refused.
#include "nodes/devices/frame_ring.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstring>
#include <thread>

#include "core/types/image.hpp"
#include "support/node_harness.hpp"
#include "support/test_support.hpp"

using namespace cathflow;
using namespace cathflow::devices;

namespace {

std::string unique_name(const char* what) {
  return "/cathflow_test_" + std::string(what) + "_" + std::to_string(::getpid());
}

std::uint16_t pattern(std::uint64_t n, std::size_t i) {
  return static_cast<std::uint16_t>((n * 40503u + i * 7u) & 0xFFFF);
}

// Forks a producer writing frames into `w` (created before the fork, so the child allocates
// nothing) every `period_us` (0 = flat out) until killed or `max_frames` written.
pid_t fork_producer(FrameRingWriter& w, int width, int height, int period_us,
                    std::uint64_t max_frames) {
  std::vector<std::uint16_t> px(static_cast<std::size_t>(width) * height);
  const pid_t pid = ::fork();
  if (pid == 0) {
    w.claim_producer();
    for (std::uint64_t n = 0; n < max_frames; ++n) {
      for (std::size_t i = 0; i < px.size(); ++i) px[i] = pattern(n, i);
      w.write(px, monotonic_ns());
      if (period_us > 0) ::usleep(static_cast<useconds_t>(period_us));
    }
    ::_exit(0);
  }
  return pid;
}

}  // namespace

TEST_CASE("frame ring: producer and consumer processes under stress, no torn frame") {
  const std::string name = unique_name("stress");
  const int W = 128, H = 96;
  FrameRingWriter w(name, W, H, 16, 3);
  struct stat st {};
  {
    const int fd = ::shm_open(name.c_str(), O_RDONLY, 0);
    REQUIRE(fd >= 0);
    REQUIRE(::fstat(fd, &st) == 0);
    ::close(fd);
  }
  CHECK((st.st_mode & 0777) == 0600);
  const pid_t child = fork_producer(w, W, H, 20, 2000000);  // as fast as the scheduler lets it
  REQUIRE(child > 0);
  FrameRingReader r(name);
  RingFrame f;
  std::uint64_t frames = 0, torn = 0, last = 0;
  bool first = true;
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1500);
  while (std::chrono::steady_clock::now() < until && frames < 2000) {
    if (!r.read_newest(f)) continue;
    ++frames;
    if (!first) CHECK(f.frame_number > last);
    first = false;
    last = f.frame_number;
    for (std::size_t i = 0; i < f.pixels.size(); ++i)
      if (f.pixels[i] != pattern(f.frame_number, i)) {
        ++torn;
        break;
      }
  }
  // Control: copying a slot without the seqlock does see frames in the middle of being written,
  // which is what the check above would catch.
  std::uint64_t unsync_torn = 0;
  {
    const int fd = ::shm_open(name.c_str(), O_RDONLY, 0);
    const auto& h = r.header();
    void* base = ::mmap(nullptr, h.segment_size, PROT_READ, MAP_SHARED, fd, 0);
    ::close(fd);
    std::vector<std::uint16_t> copy(static_cast<std::size_t>(W) * H);
    for (int k = 0; k < 3000; ++k) {
      const char* slot = static_cast<const char*>(base) + 256 + h.slot_size * (k % 3);
      std::memcpy(copy.data(), slot + 64, copy.size() * 2);  // stride 256 = W*2: contiguous
      const auto n = reinterpret_cast<const SlotHeader*>(slot)->frame_number;
      for (std::size_t i = 0; i < copy.size(); ++i)
        if (copy[i] != pattern(n, i)) {
          ++unsync_torn;
          break;
        }
    }
    ::munmap(base, h.segment_size);
  }
  ::kill(child, SIGKILL);
  ::waitpid(child, nullptr, 0);
  WARN("frame ring stress: " << frames << " whole frames read in 1.5 s, producer wrote "
                             << r.header().published.load() << ", dropped " << r.dropped()
                             << ", torn " << torn << "; unsynchronised control copies torn: "
                             << unsync_torn << " of 3000");
  CHECK(frames >= 20);
  CHECK(torn == 0);
  // Drops depend on scheduling; they are counted from the frame numbers (reported above).
}

TEST_CASE(
    "devices.FrameGrabberShm: frames with timestamps; producer killed -> error within 200 ms") {
  const std::string name = unique_name("kill");
  const int W = 64, H = 48;
  FrameRingWriter w(name, W, H, 8, 4);
  const pid_t child = fork_producer(w, W, H, 10000, 1000000);  // 100 frames/s
  REQUIRE(child > 0);
  auto node = test::make_node("devices.FrameGrabberShm",
                              json{{"segment", name}, {"on_producer_gone", "fail"}});
  for (int i = 0; i < 20; ++i) REQUIRE(node.node->generate(*node.ctx));
  const auto frames = node.ctx->take("frames");
  REQUIRE(frames.size() == 20);
  const auto f = frames.back().as<XrayFrame>();
  CHECK(f->width == W);
  CHECK(f->bits == 8);
  CHECK(f->pixels[5] == (pattern(f->frame_number, 5) & 0xFF));
  CHECK(frames.back().timestamp_ns == f->timestamp_ns);
  CHECK(frames.back().timestamp_ns > frames.front().timestamp_ns);

  // Stop the producer: the node warns "stalled" and goes on waiting; it resumes with the
  // producer.
  FrameRingReader r(name);
  ::kill(child, SIGSTOP);
  std::thread resume([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    CHECK(r.producer_silence_ms() > 150);
    CHECK(r.producer_alive());
    ::kill(child, SIGCONT);
  });
  CHECK(node.node->generate(*node.ctx));
  resume.join();
  bool warned = false;
  for (const auto& m : node.ctx->warnings)
    warned = warned || m.find("stalled") != std::string::npos;
  CHECK(warned);

  // Kill it: generate() must fail, naming the producer, soon after.
  std::chrono::steady_clock::time_point killed;
  std::thread killer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    killed = std::chrono::steady_clock::now();
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
  });
  std::string error;
  try {
    while (node.node->generate(*node.ctx)) {
    }
  } catch (const std::exception& e) {
    error = e.what();
  }
  const auto detected = std::chrono::steady_clock::now();
  killer.join();
  const double ms = std::chrono::duration<double, std::milli>(detected - killed).count();
  WARN("producer killed: reported after " << ms << " ms: " << error);
  CHECK_THAT(error, Catch::Contains(name) && Catch::Contains("has gone"));
  CHECK(ms <= 200);
}

TEST_CASE("frame ring: corrupt headers are refused with the field named") {
  const std::string name = unique_name("corrupt");
  FrameRingWriter w(name, 32, 32, 16, 2);
  const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
  REQUIRE(fd >= 0);
  auto* h = static_cast<RingHeader*>(
      ::mmap(nullptr, sizeof(RingHeader), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0));
  ::close(fd);
  REQUIRE(h != MAP_FAILED);
  CHECK_NOTHROW(FrameRingReader(name));
  auto refused = [&](auto&& corrupt, auto&& restore, const char* field) {
    corrupt();
    CHECK_THROWS_WITH(FrameRingReader(name), Catch::Contains(name) && Catch::Contains(field));
    restore();
  };
  refused([&] { h->magic[0] = 'X'; }, [&] { h->magic[0] = 'C'; }, "magic");
  refused([&] { h->version = 7; }, [&] { h->version = 1; }, "version");
  refused([&] { h->slot_count = 5000; }, [&] { h->slot_count = 2; }, "slot_count");
  const auto slot_size = h->slot_size;
  refused([&] { h->slot_size = (1ull << 36); }, [&] { h->slot_size = slot_size; }, "segment");
  refused(
      [&] {
        h->slot_count = 1000;
        h->segment_size = 256 + slot_size * 1000;
      },
      [&] {
        h->slot_count = 2;
        h->segment_size = 256 + slot_size * 2;
      },
      "the segment has");
  refused([&] { h->pixel_format = 3; }, [&] { h->pixel_format = 2; }, "pixel_format");
  refused([&] { h->stride = 2; }, [&] { h->stride = 64; }, "stride");
  CHECK_NOTHROW(FrameRingReader(name));
  ::munmap(h, sizeof(RingHeader));
  CHECK_THROWS_WITH(FrameRingReader("/cathflow_test_absent"), Catch::Contains("cannot open"));
}

TEST_CASE("cathflow-grabber-sim plays a DICOM XA cine into the ring for devices.FrameGrabberShm") {
  CATHFLOW_REQUIRE_SHARED_DATA(xa, "xa/angio_0002.dcm");
  const auto sim = test::binary_dir() / "bin/cathflow-grabber-sim";
  if (!std::filesystem::exists(sim)) {
    WARN("skipped: " << sim << " is not built");
    return;
  }
  const std::string name = unique_name("sim");
  const pid_t child = ::fork();
  if (child == 0) {
    ::execl(sim.c_str(), sim.c_str(), "--source", xa.c_str(), "--segment", name.c_str(), "--fps",
            "60", "--loops", "1", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  REQUIRE(child > 0);
  auto node =
      test::make_node("devices.FrameGrabberShm",
                      json{{"segment", name}, {"max_frames", 10}, {"open_timeout_s", 10.0}});
  while (node.node->generate(*node.ctx)) {
  }
  const auto frames = node.ctx->take("frames");
  ::kill(child, SIGTERM);
  int status = 0;
  ::waitpid(child, &status, 0);
  REQUIRE(frames.size() == 10);
  const auto f = frames.back().as<XrayFrame>();
  CHECK(f->width == 512);
  CHECK(f->height == 512);
  CHECK(f->bits == 8);
  std::uint64_t sum = 0;
  for (auto v : f->pixels) sum += v;
  CHECK(sum > 0);
  for (std::size_t i = 1; i < frames.size(); ++i)
    CHECK(frames[i].as<XrayFrame>()->frame_number > frames[i - 1].as<XrayFrame>()->frame_number);
}
