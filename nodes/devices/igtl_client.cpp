// nodes/devices/igtl_client.cpp — OpenIGTLink TRANSFORM client over a poll()-driven POSIX socket.
#include "nodes/devices/igtl_client.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <igtlMessageHeader.h>
#include <igtlTransformMessage.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace cathflow::devices {
namespace {
constexpr std::size_t kHeaderSize = 58;           // IGTL_HEADER_SIZE
constexpr std::uint64_t kMaxBody = 256ull << 20;  // larger bodies: a protocol error
std::uint64_t be64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}
}  // namespace

IgtlClient::IgtlClient(std::string host, int port) : host_(std::move(host)), port_(port) {}
IgtlClient::~IgtlClient() {
  close();
}

void IgtlClient::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  buf_.clear();
}

bool IgtlClient::connect(int timeout_ms, std::string& error) {
  close();
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string port = std::to_string(port_);
  const int g = ::getaddrinfo(host_.c_str(), port.c_str(), &hints, &res);
  if (g != 0) {
    error = "cannot resolve host '" + host_ + "': " + ::gai_strerror(g);
    return false;
  }
  error = "no address for '" + host_ + "'";
  for (addrinfo* a = res; a; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      error = std::string("socket: ") + std::strerror(errno);
      continue;
    }
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
    int rc = ::connect(fd, a->ai_addr, a->ai_addrlen);
    if (rc != 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      rc = ::poll(&p, 1, timeout_ms);
      if (rc == 1) {
        int err = 0;
        socklen_t len = sizeof err;
        ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
        rc = err == 0 ? 0 : -1;
        errno = err;
      } else {
        if (rc == 0 || errno == 0) errno = ETIMEDOUT;
        rc = -1;
      }
    }
    if (rc == 0) {
      const int one = 1;
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      fd_ = fd;
      ::freeaddrinfo(res);
      error.clear();
      return true;
    }
    error = "cannot connect to " + where() + ": " + std::strerror(errno);
    ::close(fd);
  }
  ::freeaddrinfo(res);
  return false;
}

// Decodes one complete message from the front of the buffer, if there is one.
bool IgtlClient::parse_one(IgtlTransform& out, bool& got, std::string& error) {
  got = false;
  if (buf_.size() < kHeaderSize) return true;
  const std::uint64_t body = be64(buf_.data() + 42);
  if (body > kMaxBody) {
    error = "protocol error from " + where() + ": body of " + std::to_string(body) +
            " bytes (not an OpenIGTLink stream?)";
    return false;
  }
  if (buf_.size() < kHeaderSize + body) return true;
  igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
  h->InitPack();
  std::memcpy(h->GetPackPointer(), buf_.data(), kHeaderSize);
  h->Unpack();
  if (std::strcmp(h->GetDeviceType(), "TRANSFORM") == 0) {
    igtl::TransformMessage::Pointer t = igtl::TransformMessage::New();
    t->SetMessageHeader(h);
    t->AllocatePack();
    if (static_cast<std::uint64_t>(t->GetPackBodySize()) != body) {
      ++skipped_bad_;
    } else {
      std::memcpy(t->GetPackBodyPointer(), buf_.data() + kHeaderSize, body);
      const int r = t->Unpack(1);
      if (r & igtl::MessageHeader::UNPACK_BODY) {
        igtl::Matrix4x4 m;
        t->GetMatrix(m);
        out.device = h->GetDeviceName();
        for (int r2 = 0; r2 < 4; ++r2)
          for (int c = 0; c < 4; ++c) out.matrix(r2, c) = m[r2][c];
        unsigned int sec = 0, frac = 0;
        h->GetTimeStamp(&sec, &frac);
        out.sender_time_s = sec + frac / 4294967296.0;
        got = true;
      } else {
        ++skipped_bad_;  // CRC mismatch or malformed body
      }
    }
  } else {
    ++skipped_other_;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<std::ptrdiff_t>(kHeaderSize + body));
  return true;
}

IgtlClient::Status IgtlClient::next(int timeout_ms, IgtlTransform& out, std::string& error) {
  if (fd_ < 0) {
    error = "not connected to " + where();
    return Status::Closed;
  }
  for (;;) {
    bool got = false;
    if (!parse_one(out, got, error)) {
      close();
      return Status::Closed;
    }
    if (got) return Status::Message;
    pollfd p{fd_, POLLIN, 0};
    const int rc = ::poll(&p, 1, timeout_ms);
    if (rc == 0) return Status::Timeout;
    if (rc < 0) {
      if (errno == EINTR) return Status::Timeout;
      error = std::string("poll: ") + std::strerror(errno);
      close();
      return Status::Closed;
    }
    std::uint8_t tmp[65536];
    const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
    if (n == 0) {
      error = "connection to " + where() + " closed by the server";
      close();
      return Status::Closed;
    }
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
      error = "connection to " + where() + " failed: " + std::strerror(errno);
      close();
      return Status::Closed;
    }
    buf_.insert(buf_.end(), tmp, tmp + n);
    timeout_ms = 0;  // parse what came, then return promptly if nothing complete
  }
}

}  // namespace cathflow::devices
