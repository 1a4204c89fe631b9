#include "robot/sim_clock.hpp"

#include <chrono>
#include <condition_variable>
#include <ctime>
#include <mutex>
#include <stdexcept>
#include <string>

#include <dds/dds.h>

#include "RosMsgs.h"

namespace robot {

struct RosClock::Impl {
  dds_entity_t topic = 0, reader = 0;
  std::mutex m;
  std::condition_variable cv;
  std::atomic<double> now{0.0};  // [s] the newest Clock message's time
  std::atomic<bool> got{false};
  std::atomic<uint64_t> received{0}, backwards{0};

  static void on_data(dds_entity_t reader, void* arg) {
    auto* self = static_cast<Impl*>(arg);
    void* samples[4] = {nullptr};
    dds_sample_info_t infos[4];
    const dds_return_t n = dds_take(reader, samples, infos, 4, 4);
    if (n <= 0) return;
    bool moved = false;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* c = static_cast<const rosgraph_msgs_msg_dds__Clock_*>(samples[i]);
      const double t = static_cast<double>(c->clock.sec) + 1e-9 * static_cast<double>(c->clock.nanosec);
      self->received.fetch_add(1, std::memory_order_relaxed);
      if (t < self->now.load(std::memory_order_relaxed)) {
        self->backwards.fetch_add(1, std::memory_order_relaxed);
        continue;
      }
      self->now.store(t, std::memory_order_release);
      self->got.store(true, std::memory_order_release);
      moved = true;
    }
    dds_return_loan(reader, samples, n);
    if (moved) {
      std::lock_guard<std::mutex> g(self->m);  // pairs with the waiters' predicate check
      self->cv.notify_all();
    }
  }
};

namespace {

std::atomic<RosClock::Impl*> g_ros{nullptr};  // the process's clock while a RosClock lives

constexpr double kRosTimeTolerance = 1e-6;  // [s] far above rounding, far below any period

double read_clock(clockid_t id) noexcept {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

double clock_now() noexcept {
  const RosClock::Impl* r = g_ros.load(std::memory_order_acquire);
  return r ? r->now.load(std::memory_order_acquire) : read_clock(CLOCK_MONOTONIC);
}

double stamp_now() noexcept {
  const RosClock::Impl* r = g_ros.load(std::memory_order_acquire);
  return r ? r->now.load(std::memory_order_acquire) : read_clock(CLOCK_REALTIME);
}

void clock_sleep_until(double t, const std::atomic<bool>& stop) noexcept {
  RosClock::Impl* r = g_ros.load(std::memory_order_acquire);
  if (!r) {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(t);
    ts.tv_nsec = static_cast<long>((t - static_cast<double>(ts.tv_sec)) * 1e9);
    // EINTR (a signal) returns early: the loop then sees the stop flag.
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    return;
  }
  std::unique_lock<std::mutex> lk(r->m);
  // ROS time comes in whole nanoseconds while deadlines are sums of periods in floating
  // point: 6 x 0.1 s is a little over 0.6 s, and the tick at 0.6 s must count.
  const double due = t - kRosTimeTolerance;
  // A signal handler cannot notify a condition variable: the stop flag is polled.
  while (!stop.load() && r->now.load(std::memory_order_acquire) < due)
    r->cv.wait_for(lk, std::chrono::milliseconds(50));
}

RosClock::RosClock(int32_t participant) : impl_(std::make_unique<Impl>()) {
  impl_->topic = dds_create_topic(participant, &rosgraph_msgs_msg_dds__Clock__desc, "rt/clock",
                                  nullptr, nullptr);
  if (impl_->topic < 0)
    throw std::runtime_error(std::string("DDS: create topic rt/clock: ") + dds_strretcode(impl_->topic));
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
  dds_listener_t* l = dds_create_listener(impl_.get());
  dds_lset_data_available(l, &Impl::on_data);
  impl_->reader = dds_create_reader(participant, impl_->topic, q, l);
  dds_delete_listener(l);
  dds_delete_qos(q);
  if (impl_->reader < 0)
    throw std::runtime_error(std::string("DDS: create reader on rt/clock: ") +
                             dds_strretcode(impl_->reader));
  g_ros.store(impl_.get(), std::memory_order_release);
}

RosClock::~RosClock() {
  g_ros.store(nullptr, std::memory_order_release);
  if (impl_->reader > 0) dds_delete(impl_->reader);  // waits for a running listener
}

bool RosClock::wait_first(const std::atomic<bool>& stop, double timeout_s) const {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  std::unique_lock<std::mutex> lk(impl_->m);
  while (!stop.load() && !impl_->got.load(std::memory_order_acquire)) {
    if (std::chrono::steady_clock::now() >= end) return false;
    impl_->cv.wait_for(lk, std::chrono::milliseconds(50));
  }
  return impl_->got.load(std::memory_order_acquire);
}

uint64_t RosClock::received() const noexcept { return impl_->received.load(); }
uint64_t RosClock::backwards() const noexcept { return impl_->backwards.load(); }

}  // namespace robot
