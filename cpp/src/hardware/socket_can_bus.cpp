#include "sylva/hardware/socket_can_bus.hpp"

#include <cerrno>
#include <chrono>
#include <cstring>

#include "sylva/core/error.hpp"
#include "sylva/hardware/can_error.hpp"

#if defined(__linux__)
#include <linux/can.h>
#include <linux/can/netlink.h>
#include <linux/can/raw.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>
#define SYLVA_HAVE_SOCKETCAN 1
#endif

namespace sylva::hardware {

void SocketCanBusConfig::visitFields(FieldVisitor& v) {
  v.field("interface", interface);
  v.field("fd_frames", fd_frames);
  v.field("receive_own_messages", receive_own_messages);
  v.field("loopback", loopback);
  v.field("send_timeout_s", send_timeout_s);
  v.field("receive_buffer_bytes", receive_buffer_bytes);
}

void SocketCanBusConfig::validate() const {
  require(!interface.empty() && interface.size() < 16, "SocketCanBusConfig.interface must have 1-15 characters");
  require(send_timeout_s >= 0, "SocketCanBusConfig.send_timeout_s must be >= 0");
  require(receive_buffer_bytes >= 0, "SocketCanBusConfig.receive_buffer_bytes must be >= 0");
}

#if SYLVA_HAVE_SOCKETCAN

namespace {
timespec toTimespec(double s) {
  if (s < 0) s = 0;
  timespec ts;
  ts.tv_sec = static_cast<time_t>(s);
  ts.tv_nsec = static_cast<long>((s - static_cast<double>(ts.tv_sec)) * 1e9);
  return ts;
}
double monotonicS() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}
}  // namespace

bool SocketCanBus::available() noexcept {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

SocketCanBus::SocketCanBus(const SocketCanBusConfig& config) : config_(config) {
  config_.validate();
  const std::string& ifn = config_.interface;
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0)
    throw IoError(ifn, std::string("cannot create a raw CAN socket (does this kernel have AF_CAN / can-raw?): ") +
                           std::strerror(errno));
  auto fail = [&](const std::string& what) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    throw IoError(ifn, what + ": " + std::strerror(e));
  };
  ifindex_ = static_cast<int>(if_nametoindex(ifn.c_str()));
  if (ifindex_ == 0) fail("no such CAN interface");
  const can_err_mask_t err_mask = CAN_ERR_MASK;  // every error class: the bus state needs them
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) fail("CAN_RAW_ERR_FILTER");
  const int one = 1, zero = 0;
  if (config_.fd_frames && setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &one, sizeof(one)) != 0)
    fail("CAN_RAW_FD_FRAMES (kernel without CAN FD support)");
  const int own = config_.receive_own_messages ? 1 : 0;
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof(own)) != 0) fail("CAN_RAW_RECV_OWN_MSGS");
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_LOOPBACK, config_.loopback ? &one : &zero, sizeof(int)) != 0) fail("CAN_RAW_LOOPBACK");
  if (setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof(one)) != 0) fail("SO_TIMESTAMPNS");
  if (config_.receive_buffer_bytes > 0 &&
      setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &config_.receive_buffer_bytes, sizeof(int)) != 0)
    fail("SO_RCVBUF");
  sockaddr_can addr;
  std::memset(&addr, 0, sizeof(addr));
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex_;
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) fail("cannot bind the CAN socket");
}

SocketCanBus::~SocketCanBus() {
  if (fd_ >= 0) ::close(fd_);
}

CanIoStatus SocketCanBus::send(const CanFrame& frame) noexcept {
  if (!frame.valid() || frame.error) return CanIoStatus::InvalidFrame;
  if (frame.fd && !config_.fd_frames) return CanIoStatus::InvalidFrame;
  if (state_.load() == CanBusState::BusOff) return CanIoStatus::BusOff;
  canfd_frame out;
  std::memset(&out, 0, sizeof(out));
  out.can_id = frame.id | (frame.extended ? CAN_EFF_FLAG : 0u) | (frame.remote ? CAN_RTR_FLAG : 0u);
  out.len = frame.length;
  if (frame.fd) out.flags = static_cast<__u8>((frame.bitrate_switch ? CANFD_BRS : 0) | (frame.error_state ? CANFD_ESI : 0));
  if (!frame.remote) std::memcpy(out.data, frame.data.data(), frame.length);
  const std::size_t mtu = frame.fd ? CANFD_MTU : CAN_MTU;
  const double deadline = monotonicS() + config_.send_timeout_s;
  for (;;) {
    const ssize_t n = ::write(fd_, &out, mtu);
    if (n == static_cast<ssize_t>(mtu)) {
      ++sent_;
      return CanIoStatus::Ok;
    }
    const int e = n < 0 ? errno : EIO;
    last_errno_ = e;
    if (e == EINTR) continue;
    if (e == EAGAIN || e == ENOBUFS) {  // transmit queue full: wait briefly for room
      const double left = deadline - monotonicS();
      if (left <= 0) return CanIoStatus::Timeout;
      pollfd p{fd_, POLLOUT, 0};
      const timespec ts = toTimespec(left);
      ::ppoll(&p, 1, &ts, nullptr);
      continue;
    }
    if (e == ENETDOWN) return CanIoStatus::BusOff;
    return CanIoStatus::Error;
  }
}

CanIoStatus SocketCanBus::receive(CanFrame& frame, double timeout_s) noexcept {
  const bool forever = timeout_s < 0;
  const double deadline = monotonicS() + (forever ? 0.0 : timeout_s);
  canfd_frame in;
  alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(__u32))];
  for (;;) {
    iovec iov{&in, sizeof(in)};
    msghdr msg;
    std::memset(&msg, 0, sizeof(msg));
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof(control);
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      const int e = errno;
      if (e == EINTR) continue;
      if (e != EAGAIN && e != EWOULDBLOCK) {
        last_errno_ = e;
        return e == ENETDOWN ? CanIoStatus::BusOff : CanIoStatus::Error;
      }
      const double left = deadline - monotonicS();
      if (!forever && left <= 0) return CanIoStatus::Timeout;
      pollfd p{fd_, POLLIN, 0};
      const timespec ts = toTimespec(left);
      const int r = ::ppoll(&p, 1, forever ? nullptr : &ts, nullptr);
      if (r < 0 && errno != EINTR) {
        last_errno_ = errno;
        return CanIoStatus::Error;
      }
      continue;
    }
    if (msg.msg_flags & MSG_TRUNC) { ++dropped_; continue; }
    CanFrame f;
    if (n == static_cast<ssize_t>(CANFD_MTU)) {
      f.fd = true;
      f.bitrate_switch = (in.flags & CANFD_BRS) != 0;
      f.error_state = (in.flags & CANFD_ESI) != 0;
    } else if (n != static_cast<ssize_t>(CAN_MTU)) {
      ++dropped_;
      continue;
    }
    f.extended = (in.can_id & CAN_EFF_FLAG) != 0;
    f.remote = (in.can_id & CAN_RTR_FLAG) != 0;
    f.error = (in.can_id & CAN_ERR_FLAG) != 0;
    f.id = in.can_id & (f.error ? CAN_ERR_MASK : (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK));
    if (f.error) f.extended = true;
    f.length = in.len > (f.fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN) ? static_cast<std::uint8_t>(f.fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN) : in.len;
    std::memcpy(f.data.data(), in.data, f.length);
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof(ts));
        f.timestamp_s = static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
      }
    }
    if (f.timestamp_s == 0) f.timestamp_s = now();
    if (f.error) {
      ++error_frames_;
      CanErrorInfo info;
      decodeCanError(f, info);
      state_ = info.impliedState(state_.load());
      if (info.has_counters || (info.classes & kCanErrBusOff)) {
        tx_errors_ = info.tx_error_counter;
        rx_errors_ = info.rx_error_counter;
      }
      if (!return_errors_.load()) continue;
    } else {
      ++received_;
    }
    frame = f;
    return CanIoStatus::Ok;
  }
}

void SocketCanBus::setFilters(const std::vector<CanFilter>& filters) {
  std::vector<can_filter> k;
  for (const CanFilter& f : filters) {
    can_filter c;
    c.can_id = f.id | (f.match_id_kind && f.extended ? CAN_EFF_FLAG : 0u) | (f.invert ? CAN_INV_FILTER : 0u);
    c.can_mask = f.mask | (f.match_id_kind ? CAN_EFF_FLAG : 0u);
    k.push_back(c);
  }
  const void* data = k.empty() ? nullptr : k.data();
  // No filters at all = receive everything: the kernel's default filter is id 0 / mask 0.
  can_filter all{0, 0};
  if (k.empty()) data = &all;
  const socklen_t len = static_cast<socklen_t>((k.empty() ? 1 : k.size()) * sizeof(can_filter));
  if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, data, len) != 0)
    throw IoError(config_.interface, std::string("CAN_RAW_FILTER: ") + std::strerror(errno));
}

void SocketCanBus::receiveErrorFrames(bool enabled) { return_errors_ = enabled; }

bool SocketCanBus::recover() noexcept {
  if (state_.load() != CanBusState::BusOff) return true;
  // rtnetlink: RTM_NEWLINK { IFLA_LINKINFO { IFLA_INFO_KIND "can", IFLA_INFO_DATA { IFLA_CAN_RESTART = 1 } } }
  const int nl = ::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (nl < 0) {
    last_errno_ = errno;
    return false;
  }
  struct {
    nlmsghdr n;
    ifinfomsg i;
    char buf[128];
  } req;
  std::memset(&req, 0, sizeof(req));
  req.n.nlmsg_len = NLMSG_LENGTH(sizeof(ifinfomsg));
  req.n.nlmsg_type = RTM_NEWLINK;
  req.n.nlmsg_flags = NLM_F_REQUEST | NLM_F_ACK;
  req.n.nlmsg_seq = 1;
  req.i.ifi_family = AF_UNSPEC;
  req.i.ifi_index = ifindex_;
  auto tail = [&]() { return reinterpret_cast<rtattr*>(reinterpret_cast<char*>(&req) + NLMSG_ALIGN(req.n.nlmsg_len)); };
  auto add = [&](unsigned short type, const void* data, std::size_t len) {
    rtattr* a = tail();
    a->rta_type = type;
    a->rta_len = static_cast<unsigned short>(RTA_LENGTH(len));
    if (len) std::memcpy(RTA_DATA(a), data, len);
    req.n.nlmsg_len = static_cast<__u32>(NLMSG_ALIGN(req.n.nlmsg_len) + RTA_ALIGN(a->rta_len));
    return a;
  };
  rtattr* linkinfo = add(IFLA_LINKINFO, nullptr, 0);
  add(IFLA_INFO_KIND, "can", 3);
  rtattr* data = add(IFLA_INFO_DATA, nullptr, 0);
  const __u32 restart = 1;
  add(IFLA_CAN_RESTART, &restart, sizeof(restart));
  data->rta_len = static_cast<unsigned short>(reinterpret_cast<char*>(tail()) - reinterpret_cast<char*>(data));
  linkinfo->rta_len = static_cast<unsigned short>(reinterpret_cast<char*>(tail()) - reinterpret_cast<char*>(linkinfo));
  sockaddr_nl sa;
  std::memset(&sa, 0, sizeof(sa));
  sa.nl_family = AF_NETLINK;
  bool ok = false;
  if (::sendto(nl, &req, req.n.nlmsg_len, 0, reinterpret_cast<sockaddr*>(&sa), sizeof(sa)) >= 0) {
    alignas(nlmsghdr) char answer[512];
    pollfd p{nl, POLLIN, 0};
    const timespec ts = toTimespec(0.2);
    if (::ppoll(&p, 1, &ts, nullptr) > 0) {
      const ssize_t n = ::recv(nl, answer, sizeof(answer), 0);
      if (n >= static_cast<ssize_t>(NLMSG_LENGTH(sizeof(nlmsgerr)))) {
        const auto* h = reinterpret_cast<const nlmsghdr*>(answer);
        if (h->nlmsg_type == NLMSG_ERROR) {
          const auto* err = reinterpret_cast<const nlmsgerr*>(answer + NLMSG_LENGTH(0));
          ok = err->error == 0;
          if (!ok) last_errno_ = -err->error;
        }
      }
    }
  } else {
    last_errno_ = errno;
  }
  ::close(nl);
  if (ok) state_ = CanBusState::ErrorActive;
  return ok;
}

CanBusStatistics SocketCanBus::statistics() const noexcept {
  CanBusStatistics s;
  s.frames_sent = sent_.load();
  s.frames_received = received_.load();
  s.error_frames = error_frames_.load();
  s.frames_dropped = dropped_.load();
  s.tx_error_counter = tx_errors_.load();
  s.rx_error_counter = rx_errors_.load();
  return s;
}

double SocketCanBus::now() const noexcept {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);  // the clock of SO_TIMESTAMPNS
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

#else  // !SYLVA_HAVE_SOCKETCAN

bool SocketCanBus::available() noexcept { return false; }
SocketCanBus::SocketCanBus(const SocketCanBusConfig& config) : config_(config) {
  throw IoError(config.interface, "SocketCAN is only available on Linux");
}
SocketCanBus::~SocketCanBus() = default;
CanIoStatus SocketCanBus::send(const CanFrame&) noexcept { return CanIoStatus::Closed; }
CanIoStatus SocketCanBus::receive(CanFrame&, double) noexcept { return CanIoStatus::Closed; }
void SocketCanBus::setFilters(const std::vector<CanFilter>&) {}
void SocketCanBus::receiveErrorFrames(bool) {}
bool SocketCanBus::recover() noexcept { return false; }
CanBusStatistics SocketCanBus::statistics() const noexcept { return {}; }
double SocketCanBus::now() const noexcept {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

#endif

}  // namespace sylva::hardware
