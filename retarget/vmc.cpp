#include "retarget/vmc.hpp"

#include <lo/lo.h>

#include <Eigen/Geometry>
#include <netdb.h>

#include <charconv>

#include "core/error.hpp"
#include "render/camera.hpp"
#include "retarget/outputs.hpp"

namespace fxr::retarget {

struct VmcSender::Impl {
  std::string address;
  lo_address target = nullptr;
  std::vector<std::string> names;
  ~Impl() {
    if (target) lo_address_free(target);
  }
};

VmcSender::VmcSender(const std::string& address, std::vector<std::string> names) : impl_(std::make_unique<Impl>()) {
  impl_->address = address;
  impl_->names = std::move(names);
  const auto colon = address.rfind(':');
  const std::string host = colon == std::string::npos ? "" : address.substr(0, colon);
  const std::string port = colon == std::string::npos ? "" : address.substr(colon + 1);
  int p = 0;
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
  if (host.empty() || ec != std::errc() || end != port.data() + port.size() || p < 1 || p > 65535) {
    throw Error("--vmc " + address + ": expected HOST:PORT with a port in 1-65535 (e.g. 127.0.0.1:39539)");
  }
  // liblo resolves the host only on the first send: resolve it here, so a
  // bad host is one line before any work is done.
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  if (const int e = getaddrinfo(host.c_str(), port.c_str(), &hints, &found); e != 0) {
    throw Error("--vmc " + address + ": cannot resolve " + host + " (" + gai_strerror(e) + ")");
  }
  freeaddrinfo(found);
  impl_->target = lo_address_new_with_proto(LO_UDP, host.c_str(), port.c_str());
  if (!impl_->target) throw Error("--vmc " + address + ": cannot open a UDP address");
}

VmcSender::~VmcSender() = default;

void VmcSender::send(const FrameResult& r) {
  if (!r.found) return;
  lo_bundle b = lo_bundle_new(LO_TT_IMMEDIATE);
  const std::vector<float> arkit = to_arkit(impl_->names, r.weights);
  const auto& names = arkit_pascal_names();
  for (size_t i = 0; i < names.size(); ++i) {
    lo_message m = lo_message_new();
    lo_message_add_string(m, names[i].c_str());
    lo_message_add_float(m, arkit[i]);
    lo_bundle_add_message(b, "/VMC/Ext/Blend/Val", m);
  }
  lo_bundle_add_message(b, "/VMC/Ext/Blend/Apply", lo_message_new());
  // glTF is right-handed, Unity left-handed with x flipped: (x, y, z, w) -> (x, -y, -z, w).
  const Eigen::Quaterniond q(render::pose_rotation(r.pose));
  lo_message head = lo_message_new();
  lo_message_add_string(head, "Head");
  for (double v : {0.0, 0.0, 0.0, q.x(), -q.y(), -q.z(), q.w()}) lo_message_add_float(head, static_cast<float>(v));
  lo_bundle_add_message(b, "/VMC/Ext/Bone/Pos", head);
  const int sent = lo_send_bundle(impl_->target, b);
  lo_bundle_free_recursive(b);
  if (sent < 0) {
    const char* why = lo_address_errstr(impl_->target);
    throw Error("--vmc " + impl_->address + ": send failed (" + (why ? why : "unknown") + ")");
  }
  ++sent_;
}

}  // namespace fxr::retarget
