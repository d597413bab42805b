#pragma once
// Data-parallel training across processes: the rendezvous (from the usual
// environment variables or from Slurm's) and a process group of libtorch's
// c10d Gloo backend over TCP. No torch in this header.
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>

namespace fxr::train {

// Where the ranks meet: rank 0 serves a TCP store at addr:port.
struct Rendezvous {
  std::string addr;
  int port = 0, rank = 0, world = 1;
  std::string source;  // "env" or "slurm": said in the log
};

// An environment lookup (std::getenv in fxr; a map in the tests).
using Env = std::function<std::optional<std::string>(const std::string&)>;
Env process_env();

// MASTER_ADDR, MASTER_PORT, RANK, WORLD_SIZE when RANK or WORLD_SIZE is set;
// else Slurm's SLURM_PROCID, SLURM_NTASKS and the first node of
// SLURM_JOB_NODELIST (MASTER_ADDR / MASTER_PORT override them; the port
// defaults to 20000 + SLURM_JOB_ID % 20000, so two jobs on one node do not
// meet). Throws fxr::Error naming the missing or malformed variables.
Rendezvous rendezvous_from(const Env& env);

// The first host of a Slurm node list: "gpu[03-05,07],cpu1" -> "gpu03".
std::string first_node(const std::string& nodelist);

// One process of a group. Every call is collective: all ranks make the same
// calls in the same order. A rank that dies (its sockets close) or does not
// answer within `timeout` makes the others throw fxr::Error with one line.
class ProcessGroup {
 public:
  // Joins the group (blocks until all ranks have, at most `timeout`). The
  // network interface is GLOO_SOCKET_IFNAME when set, else the host's own.
  ProcessGroup(const Rendezvous& r, std::chrono::seconds timeout);
  ~ProcessGroup();
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;

  int rank() const;
  int world() const;
  // Sums `values` over the ranks in place, in rank order: every element
  // becomes ((v_0 + v_1) + v_2) + ... in float on every rank, the same bits
  // as one process adding the parts in that order (a ring all-reduce adds in
  // an order that depends on the element's chunk). Moves what a ring
  // all-reduce moves: each rank sums one chunk (all-to-all, then all-gather).
  void sum_in_rank_order(std::span<float> values);
  // Rank `root`'s bytes on every rank (the others' `bytes` are replaced).
  void broadcast(std::string& bytes, int root = 0);
  void barrier();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr::train
