// nodes/devices/igtl_client.hpp — an OpenIGTLink (protocol v1/v2) TCP client that receives
// TRANSFORM messages, independent of the graph (devices.TrackingStream uses it).
//
// The socket is plain POSIX (non-blocking connect with a timeout, poll() before every read), so
// a caller can wait in short steps, notice a stop promptly and tell a silent server from a closed
// connection; the messages are decoded by Debian's libopenigtlink (igtl::MessageHeader,
// igtl::TransformMessage, with the body's CRC-64 checked). Other message types are skipped.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/math/linalg.hpp"

namespace cathflow::devices {

struct IgtlTransform {
  std::string device;  // the message's device name
  Mat4 matrix = Mat4::identity();
  double sender_time_s = 0;  // the message's timestamp (sender clock), 0 when unset
};

class IgtlClient {
 public:
  IgtlClient(std::string host, int port);
  ~IgtlClient();
  IgtlClient(const IgtlClient&) = delete;
  IgtlClient& operator=(const IgtlClient&) = delete;

  /// Connects within `timeout_ms`; on failure returns false and says why in `error`.
  bool connect(int timeout_ms, std::string& error);
  bool connected() const { return fd_ >= 0; }
  void close();

  enum class Status { Message, Timeout, Closed };
  /// Waits up to `timeout_ms` for the next TRANSFORM. Closed: the peer closed the connection or
  /// it failed (`error` says which; the client is then disconnected). A message with a bad CRC
  /// or an unreadable body is skipped and counted in skipped_bad().
  Status next(int timeout_ms, IgtlTransform& out, std::string& error);

  std::uint64_t skipped_other() const { return skipped_other_; }
  std::uint64_t skipped_bad() const { return skipped_bad_; }
  std::string where() const { return host_ + ":" + std::to_string(port_); }

 private:
  bool parse_one(IgtlTransform& out, bool& got, std::string& error);
  std::string host_;
  int port_ = 0;
  int fd_ = -1;
  std::vector<std::uint8_t> buf_;
  std::uint64_t skipped_other_ = 0, skipped_bad_ = 0;
};

}  // namespace cathflow::devices
