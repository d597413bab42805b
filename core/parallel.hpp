#pragma once
// fxr's one worker pool: persistent threads, indices handed out dynamically,
// the first exception stops the handing out and is rethrown to the caller.
// Every index writes only its own output, so results do not depend on
// scheduling.
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace fxr {

class WorkerPool {
 public:
  // threads == 0 means one per hardware core. The calling thread is one of
  // them: threads == 1 starts no thread and runs everything on the caller.
  explicit WorkerPool(unsigned threads = 0);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Calls fn(i) for i in [0, n), on the pool and the calling thread; returns when
  // all are done. The first exception thrown by fn is rethrown here.
  // Requires: fn safe to run on threads() threads at once; one caller at a time
  // and never from inside fn (not re-entrant: inside fn use another pool; a
  // second job while one runs is an InternalError).
  // Ensures: after an exception, indices not yet handed out never run.
  void parallel_for(size_t n, const std::function<void(size_t)>& fn);
  // The same with the worker running it, in [0, threads()): for per-worker
  // state (a renderer, a detector) made once and reused. Worker 0 is the caller;
  // one worker runs one item at a time.
  void parallel_for(size_t n, const std::function<void(size_t item, unsigned worker)>& fn);
  unsigned threads() const { return static_cast<unsigned>(workers_.size()) + 1; }

 private:
  void worker_loop(unsigned worker);
  void run_items(unsigned worker);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(size_t, unsigned)>* job_ = nullptr;
  size_t job_size_ = 0;
  size_t next_ = 0;
  size_t active_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

}  // namespace fxr
