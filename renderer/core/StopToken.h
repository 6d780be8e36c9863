#pragma once
// Cooperative cancellation: the scheduler checks it between tiles, so a cancel lands within one tile.
#include <atomic>
#include <memory>

namespace lucent {

class StopSource;

class StopToken {
public:
  StopToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}
  bool stopRequested() const { return flag_->load(std::memory_order_relaxed); }
  void requestStop() const { flag_->store(true, std::memory_order_relaxed); }

private:
  std::shared_ptr<std::atomic<bool>> flag_;
};

}  // namespace lucent
