#include "robot/signals.hpp"

#include <csignal>
#include <cstdio>
#include <cstring>

#include <unistd.h>

namespace robot {

namespace {

std::atomic<bool>* g_stop_flag = nullptr;
std::atomic<int> g_signal{0};

// The crash handler reads these; a lock-free atomic is async-signal-safe. The fd is set
// last (release) and cleared first, so the handler never sees a half-written message.
std::atomic<int> g_emergency_fd{-1};
std::atomic<std::size_t> g_emergency_len{0};
char g_emergency_bytes[kEmergencyBytes];

// Its own stack for the crash handler: a stack overflow (deep recursion in a parser) is a
// SIGSEGV that has no stack left to run a handler on. [bytes]
constexpr std::size_t kAltStackBytes = 64 * 1024;
alignas(16) char g_alt_stack[kAltStackBytes];

constexpr int kMaxSignal = 65;  // Linux: 1..64
char g_names[kMaxSignal][24];

static_assert(std::atomic<int>::is_always_lock_free, "signal handlers need lock-free atomics");
static_assert(std::atomic<std::size_t>::is_always_lock_free, "signal handlers need lock-free atomics");
static_assert(std::atomic<bool>::is_always_lock_free, "signal handlers need lock-free atomics");

extern "C" void on_stop_signal(int sig) {
  int none = 0;
  g_signal.compare_exchange_strong(none, sig);  // the first one names the stop
  if (g_stop_flag) g_stop_flag->store(true);
}

void write_str(const char* s) {
  const ssize_t r = ::write(STDERR_FILENO, s, std::strlen(s));
  (void)r;
}

extern "C" void on_crash_signal(int sig) {
  const int fd = g_emergency_fd.load(std::memory_order_acquire);
  if (fd >= 0) {
    const ssize_t r = ::write(fd, g_emergency_bytes, g_emergency_len.load());
    (void)r;
  }
  write_str("formation-robot: fatal ");
  write_str(signal_name(sig));
  write_str(fd >= 0 ? ": zero command written to the driver, dying\n"
                    : ": no driver to stop, dying\n");
  // Die by the same signal: it stays blocked until this handler returns, then the default
  // action (a core dump) runs; a hardware fault would also recur on return.
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

void fill_names() {
  for (int s = 1; s < kMaxSignal; ++s) {
    const char* abbrev = sigabbrev_np(s);
    if (abbrev)
      std::snprintf(g_names[s], sizeof g_names[s], "SIG%s", abbrev);
    else if (s == SIGRTMIN)
      std::snprintf(g_names[s], sizeof g_names[s], "SIGRTMIN");
    else if (s > SIGRTMIN && s <= SIGRTMAX)
      std::snprintf(g_names[s], sizeof g_names[s], "SIGRTMIN+%d", s - SIGRTMIN);
    else
      std::snprintf(g_names[s], sizeof g_names[s], "signal %d", s);
  }
}

void handle(int sig, void (*fn)(int), int flags) {
  struct sigaction sa {};
  sa.sa_handler = fn;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = flags;
  sigaction(sig, &sa, nullptr);
}

}  // namespace

void install_signal_handlers(std::atomic<bool>& stop) {
  fill_names();
  g_stop_flag = &stop;
  // Default action "terminate", "core" or "stop", and catchable (signal(7)). SIGTRAP and
  // SIGSYS, sent from outside, leave a sound process: the orderly stop is better for them.
  static const int kStop[] = {SIGINT,  SIGTERM, SIGHUP,    SIGQUIT, SIGUSR1, SIGUSR2,
                              SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU, SIGXFSZ, SIGPWR,
                              SIGSTKFLT, SIGIO, SIGTRAP, SIGSYS, SIGTSTP};
  for (int s : kStop) handle(s, on_stop_signal, SA_RESTART);
  // Real-time signals terminate by default too (none is used by this program).
  for (int s = SIGRTMIN; s <= SIGRTMAX; ++s) handle(s, on_stop_signal, SA_RESTART);

  stack_t ss{};
  ss.ss_sp = g_alt_stack;
  ss.ss_size = sizeof g_alt_stack;
  sigaltstack(&ss, nullptr);
  static const int kCrash[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};
  for (int s : kCrash) handle(s, on_crash_signal, SA_ONSTACK | SA_RESETHAND);

  std::signal(SIGTTIN, SIG_IGN);
  std::signal(SIGTTOU, SIG_IGN);  // ignored: writes to the terminal go through (POSIX)
  std::signal(SIGPIPE, SIG_IGN);  // a vanished serial peer is an error code, not a death
}

int stop_signal() noexcept { return g_signal.load(); }

const char* signal_name(int sig) noexcept {
  if (sig <= 0 || sig >= kMaxSignal || !g_names[sig][0]) return "signal ?";
  return g_names[sig];
}

int exit_status_after_stop(int sig) noexcept {
  return sig == 0 || sig == SIGINT || sig == SIGTERM ? 0 : 128 + sig;
}

int finish_after_stop(int sig) {
  if (sig == 0 || sig == SIGINT || sig == SIGTERM) return 0;
  if (sig == SIGTSTP) return 128 + SIGTSTP;
  std::fflush(nullptr);
  std::signal(sig, SIG_DFL);
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, sig);
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
  std::raise(sig);
  return 128 + sig;  // a signal whose default action does not end the process
}

void arm_emergency_stop(int fd, const char* bytes, std::size_t n) noexcept {
  g_emergency_fd.store(-1, std::memory_order_release);
  if (fd < 0 || !bytes || n == 0) return;
  if (n > kEmergencyBytes) n = kEmergencyBytes;
  std::memcpy(g_emergency_bytes, bytes, n);
  g_emergency_len.store(n);
  g_emergency_fd.store(fd, std::memory_order_release);
}

void disarm_emergency_stop() noexcept { g_emergency_fd.store(-1, std::memory_order_release); }

}  // namespace robot
