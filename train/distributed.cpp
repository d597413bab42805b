#include "train/distributed.hpp"

// Debian's libtorch is built with Gloo; its c10d header hides the class
// unless told so (the define is this file's alone: see CMakeLists.txt).
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/torch.h>

#include <cstdlib>
#include <vector>

#include "core/error.hpp"

namespace fxr::train {
namespace {

// The first line of an exception's text: c10's carry a backtrace.
std::string first_line(const std::exception& e) {
  std::string s = e.what();
  return s.substr(0, s.find('\n'));
}

int parse_int(const std::string& name, const std::string& value, int lo, int hi) {
  size_t used = 0;
  long v = 0;
  try {
    v = std::stol(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != value.size() || v < lo || v > hi) {
    throw Error("--distributed: " + name + "='" + value + "' is not a whole number in [" + std::to_string(lo) + ", " +
                std::to_string(hi) + "]");
  }
  return static_cast<int>(v);
}

}  // namespace

Env process_env() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* v = std::getenv(name.c_str());
    if (!v || !*v) return std::nullopt;
    return std::string(v);
  };
}

std::string first_node(const std::string& nodelist) {
  // The first entry ends at a comma outside brackets.
  size_t end = 0;
  for (int depth = 0; end < nodelist.size(); ++end) {
    if (nodelist[end] == '[') ++depth;
    if (nodelist[end] == ']') --depth;
    if (nodelist[end] == ',' && depth == 0) break;
  }
  const std::string entry = nodelist.substr(0, end);
  const size_t open = entry.find('[');
  if (open == std::string::npos) return entry;
  const size_t close = entry.find(']', open);
  if (close == std::string::npos) throw Error("SLURM_JOB_NODELIST='" + nodelist + "': an unclosed '['");
  // The bracket's first element's first number, zero padding kept.
  const std::string inside = entry.substr(open + 1, close - open - 1);
  const std::string first = inside.substr(0, inside.find_first_of(",-"));
  return entry.substr(0, open) + first + entry.substr(close + 1);
}

Rendezvous rendezvous_from(const Env& env) {
  auto missing = [&](std::initializer_list<const char*> names) {
    std::string m;
    for (const char* n : names)
      if (!env(n)) m += (m.empty() ? "" : ", ") + std::string(n);
    return m;
  };
  Rendezvous r;
  constexpr int kMaxWorld = 1 << 16;
  if (env("RANK") || env("WORLD_SIZE")) {
    if (const std::string m = missing({"MASTER_ADDR", "MASTER_PORT", "RANK", "WORLD_SIZE"}); !m.empty()) {
      throw Error("--distributed: RANK/WORLD_SIZE given but " + m + " not set");
    }
    r.addr = *env("MASTER_ADDR");
    r.port = parse_int("MASTER_PORT", *env("MASTER_PORT"), 1, 65535);
    r.world = parse_int("WORLD_SIZE", *env("WORLD_SIZE"), 1, kMaxWorld);
    r.rank = parse_int("RANK", *env("RANK"), 0, r.world - 1);
    r.source = "env";
    return r;
  }
  if (env("SLURM_PROCID")) {
    if (const std::string m = missing({"SLURM_PROCID", "SLURM_NTASKS", "SLURM_JOB_NODELIST"}); !m.empty()) {
      throw Error("--distributed: SLURM_PROCID is set but " + m + " not (run the ranks with srun)");
    }
    r.world = parse_int("SLURM_NTASKS", *env("SLURM_NTASKS"), 1, kMaxWorld);
    r.rank = parse_int("SLURM_PROCID", *env("SLURM_PROCID"), 0, r.world - 1);
    r.addr = env("MASTER_ADDR") ? *env("MASTER_ADDR") : first_node(*env("SLURM_JOB_NODELIST"));
    if (env("MASTER_PORT")) {
      r.port = parse_int("MASTER_PORT", *env("MASTER_PORT"), 1, 65535);
    } else {
      const int job = env("SLURM_JOB_ID") ? parse_int("SLURM_JOB_ID", *env("SLURM_JOB_ID"), 0, 1 << 30) : 0;
      r.port = 20000 + job % 20000;
    }
    r.source = "slurm";
    return r;
  }
  throw Error(
      "--distributed: no rendezvous: set MASTER_ADDR, MASTER_PORT, RANK and WORLD_SIZE, or start the ranks with srun "
      "(SLURM_PROCID, SLURM_NTASKS, SLURM_JOB_NODELIST)");
}

struct ProcessGroup::Impl {
  Rendezvous where;
  std::chrono::seconds timeout{0};
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;

  std::string who() const {
    return "rank " + std::to_string(where.rank) + " of " + std::to_string(where.world);
  }
  // Waits for a collective; a peer that died or hung is one line.
  void wait(const c10::intrusive_ptr<c10d::Work>& work) const {
    try {
      work->wait(timeout);
    } catch (const std::exception& e) {
      throw Error(who() + ": lost contact with the other ranks (" + first_line(e) +
                  "): another rank died or stopped answering; see its log");
    }
  }
};

ProcessGroup::ProcessGroup(const Rendezvous& r, std::chrono::seconds timeout) : impl_(std::make_unique<Impl>()) {
  impl_->where = r;
  impl_->timeout = timeout;
  // Either step fails when a rank never comes (rank 0's store waits for the
  // others to connect; Gloo's pairs, for every peer).
  auto unmet = [&](const std::exception& e) {
    return Error(impl_->who() + ": did not meet the other ranks at " + r.addr + ":" + std::to_string(r.port) +
                 " within " + std::to_string(timeout.count()) + " s (" + first_line(e) + "): are all " +
                 std::to_string(r.world) + " ranks started, with the same MASTER_ADDR and MASTER_PORT?");
  };
  try {
    c10d::TCPStoreOptions o;
    o.port = static_cast<uint16_t>(r.port);
    o.isServer = r.rank == 0;
    o.numWorkers = static_cast<size_t>(r.world);
    o.timeout = timeout;
    impl_->store = c10::make_intrusive<c10d::TCPStore>(r.addr, o);
    auto options = c10d::ProcessGroupGloo::Options::create(timeout);
    const char* ifname = std::getenv("GLOO_SOCKET_IFNAME");
    options->devices.push_back(ifname && *ifname ? c10d::ProcessGroupGloo::createDeviceForInterface(ifname)
                                                 : c10d::ProcessGroupGloo::createDefaultDevice());
    impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, r.rank, r.world, options);
  } catch (const std::exception& e) {
    throw unmet(e);
  }
}

ProcessGroup::~ProcessGroup() = default;

int ProcessGroup::rank() const { return impl_->where.rank; }
int ProcessGroup::world() const { return impl_->where.world; }

void ProcessGroup::sum_in_rank_order(std::span<float> values) {
  const auto w = static_cast<int64_t>(impl_->where.world);
  if (w == 1) return;
  const int64_t chunk = (static_cast<int64_t>(values.size()) + w - 1) / w;
  // Rank s's chunk r lands in row s of rank r's `mine`.
  at::Tensor all = torch::zeros({w * chunk}, torch::kFloat);
  std::copy(values.begin(), values.end(), all.data_ptr<float>());
  at::Tensor mine = torch::empty({w, chunk}, torch::kFloat);
  std::vector<int64_t> counts;  // empty: equal splits
  impl_->wait(impl_->group->alltoall_base(mine, all, counts, counts));
  at::Tensor sum = mine[0].clone();
  float* acc = sum.data_ptr<float>();
  for (int64_t s = 1; s < w; ++s) {
    const float* part = mine[s].data_ptr<float>();
    for (int64_t i = 0; i < chunk; ++i) acc[i] += part[i];
  }
  std::vector<std::vector<at::Tensor>> gathered(1);
  for (int64_t s = 0; s < w; ++s) gathered[0].push_back(all.narrow(0, s * chunk, chunk));
  std::vector<at::Tensor> input{sum};
  impl_->wait(impl_->group->allgather(gathered, input));
  std::copy_n(all.data_ptr<float>(), values.size(), values.data());
}

void ProcessGroup::broadcast(std::string& bytes, int root) {
  c10d::BroadcastOptions o;
  o.rootRank = root;
  std::vector<at::Tensor> size{torch::tensor({static_cast<int64_t>(bytes.size())}, torch::kLong)};
  impl_->wait(impl_->group->broadcast(size, o));
  bytes.resize(static_cast<size_t>(size[0].item<int64_t>()));
  if (bytes.empty()) return;
  std::vector<at::Tensor> data{torch::from_blob(bytes.data(), {static_cast<int64_t>(bytes.size())}, torch::kUInt8)};
  impl_->wait(impl_->group->broadcast(data, o));
}

void ProcessGroup::barrier() { impl_->wait(impl_->group->barrier()); }

}  // namespace fxr::train
