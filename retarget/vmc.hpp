#pragma once
// Live output to avatar apps (VSeeFace, VTube Studio, Warudo, VNyan): each
// frame as the VMC protocol's OSC messages over UDP, sent with liblo.
#include <memory>
#include <string>
#include <vector>

#include "retarget/pipeline.hpp"

namespace fxr::retarget {

// Per frame with a face, one OSC bundle: /VMC/Ext/Blend/Val (name, value) for
// each of ARKit's 52 shapes in PascalCase (the clip names of VSeeFace's
// "perfect sync"), /VMC/Ext/Blend/Apply, then /VMC/Ext/Bone/Pos "Head" with a
// zero position and the head's rotation as a quaternion in Unity's
// left-handed frame (the character's glTF frame with x mirrored). A frame
// without a face sends nothing, so the avatar holds its last expression.
class VmcSender {
 public:
  // `address` is HOST:PORT. Throws fxr::Error naming it when the port is not
  // a number in 1-65535 or the host cannot be resolved.
  VmcSender(const std::string& address, std::vector<std::string> names);
  ~VmcSender();
  VmcSender(const VmcSender&) = delete;
  VmcSender& operator=(const VmcSender&) = delete;
  // Throws fxr::Error when the bundle cannot be sent.
  void send(const FrameResult& r);
  size_t bundles_sent() const { return sent_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  size_t sent_ = 0;
};

}  // namespace fxr::retarget
