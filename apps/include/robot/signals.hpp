#pragma once
//! @file signals.hpp
//! How the robot ends on a signal: the motors stop first, whatever the signal.
//!
//! Three classes (docs/deployment.md, "Signals"):
//!  - stop signals: every catchable signal whose default action ends or stops the process
//!    (SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGUSR1/2, SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU,
//!    SIGXFSZ, SIGPWR, SIGSTKFLT, SIGIO, SIGTRAP, SIGSYS, SIGTSTP and SIGRTMIN..SIGRTMAX).
//!    The handler only sets the stop flag; the loop then commands zero, puts the axes idle,
//!    flushes the log, and main() ends the way the signal asked (finish_after_stop()).
//!  - crash signals (SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT): the process state cannot be
//!    trusted, so the handler (on its own stack) writes the driver's prepared zero command
//!    to the driver's file descriptor with write(2), async-signal-safe, then dies by the
//!    signal. Best effort: a CAN socket or serial port that is gone, or a crash in another
//!    thread's overflowed stack, leaves the ODrive's own watchdog as the only stop.
//!  - SIGTTIN/SIGTTOU are ignored: a robot run in a background shell job must not be
//!    stopped by the terminal while its motors turn.
//! SIGKILL and SIGSTOP cannot be caught: only the ODrive's watchdog stops the motors then.

#include <atomic>
#include <cstddef>

namespace robot {

//! Installs the handlers above; `stop` is set by any stop signal. Call once, early.
void install_signal_handlers(std::atomic<bool>& stop);

//! The first stop signal received, 0 if none.
int stop_signal() noexcept;

//! "SIGHUP", "SIGRTMIN+3", ... ("signal N" for an unknown number). Static storage.
const char* signal_name(int sig) noexcept;

//! After the orderly stop for stop_signal() == sig: SIGINT and SIGTERM return exit code 0
//! (the operator's stop); SIGTSTP returns 128 + SIGTSTP (the robot cannot be paused: it
//! ends instead); any other signal is re-raised with its default action so the parent
//! sees the death it asked for (a core dump for SIGQUIT). Returns only an exit code.
int finish_after_stop(int sig);

//! The status a shell reports for finish_after_stop(sig): 0, or 128 + sig (as `$?` shows a
//! death by signal sig). For the log's stop event.
int exit_status_after_stop(int sig) noexcept;

//! The bytes that command zero on the driver's open file descriptor `fd`, for the crash
//! handler (at most kEmergencyBytes; longer is truncated). Called by the loop after a
//! driver opens; `fd` < 0 or an empty message clears it.
constexpr std::size_t kEmergencyBytes = 256;
void arm_emergency_stop(int fd, const char* bytes, std::size_t n) noexcept;
void disarm_emergency_stop() noexcept;

}  // namespace robot
