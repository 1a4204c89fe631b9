#pragma once
//! @file odrive_ascii.hpp
//! ODrive's ASCII protocol lines (docs.odriverobotics.com, "ASCII protocol"), pure
//! functions so that the framing is unit-tested against known strings.

#include <string>

namespace robot::odrive_ascii {

//! XOR of every byte: the optional `*<checksum>` suffix of a command line.
unsigned checksum(const std::string& line) noexcept;
//! Appends " *<checksum>" if asked, then "\n".
std::string finish(const std::string& line, bool with_checksum);
//! `v <axis> <turns/s> 0`: velocity setpoint with zero torque feed-forward. Also feeds the
//! axis watchdog.
std::string velocity(int axis, double turns_s, bool with_checksum = false);
//! `u <axis>`: feeds the watchdog without touching the setpoint.
std::string feed_watchdog(int axis, bool with_checksum = false);
//! `w axis<N>.<property> <value>`.
std::string write_property(int axis, const std::string& property, const std::string& value,
                           bool with_checksum = false);

}  // namespace robot::odrive_ascii
