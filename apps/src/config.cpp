#include "robot/config.hpp"

#include <climits>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <formation/geometry.hpp>
#include <formation/text_file.hpp>
#include <yaml-cpp/depthguard.h>

#include "config_ros.hpp"
#include "config_controller.hpp"
#include "config_path.hpp"
#include "config_section.hpp"
#include "config_sources.hpp"  // issue 25: robot.clock, dds: cameras

namespace robot {

ConfigError::ConfigError(std::string key, std::string value, std::string problem)
    : std::runtime_error("config error: " + key + " = " + (value.empty() ? "(missing)" : value) +
                         ": " + problem),
      key_(std::move(key)),
      value_(std::move(value)),
      problem_(std::move(problem)) {}

const char* to_string(Role r) noexcept { return r == Role::Leader ? "leader" : "follower"; }

namespace {

using config_yaml::join;
using config_yaml::Section;
using config_yaml::show;

constexpr double kDeg = formation::kPi / 180.0;

constexpr double kInf = INFINITY;

std::string resolve(const std::string& base, const std::string& p) {
  if (p.empty() || p == "-" || p[0] == '/' || p.rfind("/dev/", 0) == 0) return p;
  if (base.empty() || base == ".") return p;
  return base + "/" + p;
}

//! Empty if `p` is a regular file this process may read, else why not. stat() only: an
//! ifstream on a FIFO waited for a writer forever.
std::string regular_file_problem(const std::string& p) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) return errno == ENOENT ? "file not found" : std::strerror(errno);
  if (S_ISDIR(st.st_mode)) return "is a directory, not a file";
  if (!S_ISREG(st.st_mode)) return "is a device, FIFO or socket, not a regular file";
  // Opened, not access(): as the later read will (effective ids), and qemu-user's -L
  // redirects open() and stat() to the sysroot but not access() (tools/arm64.sh).
  const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) return std::string("cannot read: ") + std::strerror(errno);
  ::close(fd);
  return "";
}

bool file_exists(const std::string& p) { return regular_file_problem(p).empty(); }

void require_file(const std::string& key, const std::string& p) {
  const std::string problem = regular_file_problem(p);
  if (!problem.empty()) throw ConfigError(key, p, problem);
}

//! A value as an error shows it: printable, and short (a 65,600-character namespace).
std::string shown(const std::string& v) {
  constexpr std::size_t kShown = 60;
  std::string out;
  for (std::size_t i = 0; i < v.size() && i < kShown; ++i) {
    const unsigned char ch = static_cast<unsigned char>(v[i]);
    if (ch >= 0x20 && ch < 0x7f) {
      out += static_cast<char>(ch);
    } else {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02X", ch);
      out += b;
    }
  }
  if (v.size() > kShown) out += "... (" + std::to_string(v.size()) + " characters)";
  return v.empty() ? "\"\"" : out;
}

// RTPS limits a topic name to 256 characters with its terminator (ROS 2 design, "Topic and
// Service name mapping to DDS"); the longest topic is rt/<ns>/formation/leader_pose
// (ros_topics.hpp; the camera image channels are in MCAP files only, not on DDS).
constexpr std::size_t kMaxDdsTopicChars = 255;
constexpr std::size_t kMaxNamespaceChars =
    kMaxDdsTopicChars - std::char_traits<char>::length("rt/") -
    std::char_traits<char>::length("/formation/leader_pose");

//! A ROS 2 namespace as DDS topics carry it: tokens of [A-Za-z0-9_], not starting with a
//! digit, joined by single '/', no "__" (reserved), no leading or trailing '/'.
void check_ros_namespace(const std::string& key, const std::string& v) {
  const auto bad = [&](const std::string& why) { throw ConfigError(key, shown(v), why); };
  if (v.empty()) bad("must not be empty");
  if (v.size() > kMaxNamespaceChars)
    bad("must be at most " + std::to_string(kMaxNamespaceChars) +
        " characters (DDS topic names end at " + std::to_string(kMaxDdsTopicChars) + ")");
  for (unsigned char ch : v)
    if (!(std::isalnum(ch) && ch < 0x80) && ch != '_' && ch != '/') {
      char b[8];
      std::snprintf(b, sizeof b, ch >= 0x20 && ch < 0x7f ? "'%c'" : "0x%02X", ch);
      bad(std::string("character ") + b +
          " is not allowed: ROS 2 names take ASCII letters, digits, '_' and '/'");
    }
  if (v.front() == '/' || v.back() == '/') bad("must not start or end with '/'");
  std::size_t start = 0;
  while (start <= v.size()) {
    const std::size_t end = std::min(v.find('/', start), v.size());
    const std::string token = v.substr(start, end - start);
    if (token.empty()) bad("must not contain \"//\"");
    if (std::isdigit(static_cast<unsigned char>(token[0])))
      bad("\"" + shown(token) + "\": a name token must not start with a digit");
    start = end + 1;
  }
  if (v.find("__") != std::string::npos) bad("must not contain \"__\" (reserved by ROS 2)");
}

//! An image pattern's number field: only `%d` or `%0Nd` / `%Nd` (N < 10), once, and no
//! other '%'. The pattern was passed to snprintf as its format: `%s` or `%n` crashed.
void check_image_pattern(const std::string& key, const std::string& p) {
  const std::size_t pc = p.find('%');
  if (pc == std::string::npos) return;
  std::size_t i = pc + 1;
  if (i < p.size() && p[i] == '0') ++i;
  if (i < p.size() && p[i] >= '1' && p[i] <= '9') ++i;
  if (i >= p.size() || p[i] != 'd' || p.find('%', i) != std::string::npos)
    throw ConfigError(key, p,
                      "an image pattern takes one number field, %d or %0Nd (frames/img_%04d.png), "
                      "or a glob (frames/*.png); no other '%'");
}

//! Empty when `t` is a well-formed XML document whose root element is `root`, else the
//! problem. Enough to tell a Cyclone DDS config from an empty file, a directory listing or
//! a fragment (Cyclone then ran on its defaults: every interface, multicast); Cyclone's
//! own parser checks the elements.
std::string xml_problem(const std::string& t, const std::string& root) {
  std::size_t i = 0, line = 1;
  const auto advance = [&](std::size_t to) {
    for (; i < to && i < t.size(); ++i)
      if (t[i] == '\n') ++line;
  };
  const auto at = [&](const char* s) { return t.compare(i, std::strlen(s), s) == 0; };
  const auto where = [&] { return " (line " + std::to_string(line) + ")"; };
  const auto skip_past = [&](const char* end) {
    const std::size_t p = t.find(end, i);
    if (p == std::string::npos) return false;
    advance(p + std::strlen(end));
    return true;
  };
  const auto space = [&] { return i < t.size() && std::isspace(static_cast<unsigned char>(t[i])); };
  const auto name_end = [&] {
    while (i < t.size() && !std::isspace(static_cast<unsigned char>(t[i])) && t[i] != '>' &&
           t[i] != '/' && t[i] != '<')
      advance(i + 1);
  };
  if (at("\xEF\xBB\xBF")) i = 3;  // UTF-8 byte order mark
  std::vector<std::string> open;
  std::string first;
  bool closed_root = false;
  while (true) {
    if (open.empty())
      while (space()) advance(i + 1);
    if (i >= t.size()) break;
    if (t[i] != '<') {
      if (open.empty()) return "text outside the root element" + where();
      const std::size_t p = t.find('<', i);
      advance(p == std::string::npos ? t.size() : p);
      continue;
    }
    if (at("<!--")) {
      if (!skip_past("-->")) return "a comment is never closed" + where();
    } else if (at("<?")) {
      if (!skip_past("?>")) return "a <?...?> is never closed" + where();
    } else if (at("<![CDATA[")) {
      if (open.empty()) return "CDATA outside the root element" + where();
      if (!skip_past("]]>")) return "a CDATA section is never closed" + where();
    } else if (at("<!")) {
      return "a DOCTYPE or other declaration is not allowed" + where();
    } else if (at("</")) {
      advance(i + 2);
      const std::size_t s = i;
      name_end();
      const std::string name = t.substr(s, i - s);
      while (space()) advance(i + 1);
      if (i >= t.size() || t[i] != '>') return "a malformed end tag </" + name + where();
      advance(i + 1);
      if (open.empty() || open.back() != name)
        return "</" + name + "> closes " + (open.empty() ? "nothing" : "<" + open.back() + ">") + where();
      open.pop_back();
      closed_root = open.empty();
    } else {
      if (closed_root && open.empty()) return "a second root element" + where();
      advance(i + 1);
      const std::size_t s = i;
      name_end();
      const std::string name = t.substr(s, i - s);
      if (name.empty()) return "a malformed tag" + where();
      bool self_closing = false;
      while (true) {
        if (i >= t.size()) return "<" + name + " is never closed" + where();
        const char c = t[i];
        if (c == '"' || c == '\'') {
          const std::size_t p = t.find(c, i + 1);
          if (p == std::string::npos) return "an attribute value is never closed" + where();
          advance(p + 1);
        } else if (c == '<') {
          return "'<' inside the tag <" + name + where();
        } else if (c == '>') {
          advance(i + 1);
          break;
        } else if (c == '/' && i + 1 < t.size() && t[i + 1] == '>') {
          self_closing = true;
          advance(i + 2);
          break;
        } else {
          advance(i + 1);
        }
      }
      if (first.empty()) first = name;
      if (self_closing) {
        closed_root = closed_root || open.empty();
      } else {
        open.push_back(name);
        if (open.size() > static_cast<std::size_t>(formation::kMaxNestingDepth))
          return "elements nested too deep" + where();
      }
    }
  }
  if (!open.empty()) return "<" + open.back() + "> is never closed";
  if (first.empty()) return "has no XML element (an empty file?)";
  if (first != root) return "the root element is <" + first + ">, not <" + root + ">";
  return "";
}

//! Every mapping of the file says each key once: yaml-cpp keeps both copies and reads the
//! first, PyYAML (the simulator) the last, so a duplicate meant two different robots.
//! `budget` bounds the walk (aliases can make a small file a huge tree).
void check_unique_keys(const YAML::Node& n, const std::string& where, long& budget) {
  constexpr long kMaxNodes = 200000;
  if (--budget < 0)
    throw ConfigError("(file)", "", "has more than " + std::to_string(kMaxNodes) +
                                        " nodes (aliases counted each time they are used)");
  if (n.IsMap()) {
    std::set<std::string> seen;
    for (const auto& kv : n) {
      if (!kv.first.IsScalar())
        throw ConfigError(where.empty() ? "(top level)" : where, show(kv.first),
                          "keys must be plain names");
      const std::string k = kv.first.Scalar();
      const std::string key = join(where, k);
      if (!seen.insert(k).second)
        throw ConfigError(key, show(kv.second),
                          "given twice in one mapping (again on line " +
                              std::to_string(kv.first.Mark().line + 1) + "): say each key once");
      check_unique_keys(kv.second, key, budget);
    }
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i)
      check_unique_keys(n[i], where + "[" + std::to_string(i) + "]", budget);
  }
}

}  // namespace

RobotConfig parse_config(const std::string& text, const std::string& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::DeepRecursion& e) {  // yaml-cpp 0.7 stops at 500 levels
    throw ConfigError("(file)", "line " + std::to_string(e.mark.line + 1),
                      "nested more than " + std::to_string(e.depth() - 1) + " levels deep");
  } catch (const YAML::ParserException& e) {
    throw ConfigError("(file)", "line " + std::to_string(e.mark.line + 1), e.msg);
  }
  if (!root.IsDefined() || root.IsNull()) throw ConfigError("(file)", "", "is empty");
  long node_budget = 200000;
  check_unique_keys(root, "", node_budget);
  RobotConfig c;
  Section top(root, "");

  {
    Section r = top.sub("robot");
    if (!top.has("robot")) throw ConfigError("robot", "", "is required (robot.id, robot.role)");
    if (!r.has("id")) throw ConfigError("robot.id", "", "is required");
    c.id = r.integer("id", 0, 0, 255);  // mark IDs: 0..255
    c.ns = r.string("namespace", "robot" + std::to_string(c.id));
    check_ros_namespace("robot.namespace", c.ns);
    if (!r.has("role")) throw ConfigError("robot.role", "", "is required (leader or follower)");
    c.role = r.choice("role", "follower", {"leader", "follower"}) == "leader" ? Role::Leader
                                                                               : Role::Follower;
    c.period = r.number("period_s", 0.1, 0.005, 2.0);
    c.duration = r.number("duration_s", 0.0, 0.0, kInf);
    c.clock = config_yaml::read_clock(r);  // issue 25
    r.done();
  }

  config_yaml::read_limits(top, c);  // either vocabulary (config_path.cpp)
  config_yaml::read_controller(top, c);  // controller: and avoidance: (config_controller.cpp)

  {
    Section f = top.sub("follower");
    if (c.role == Role::Follower) {
      if (!top.has("follower"))
        throw ConfigError("follower", "", "is required when robot.role is follower");
      if (!f.has("leader_id")) throw ConfigError("follower.leader_id", "", "is required");
      c.leader_id = f.integer("leader_id", -1, 0, 255);
      if (c.leader_id == c.id)
        throw ConfigError("follower.leader_id", std::to_string(c.leader_id),
                          "must differ from robot.id");
      c.leader_ns = f.string("leader_namespace", "robot" + std::to_string(c.leader_id));
      check_ros_namespace("follower.leader_namespace", c.leader_ns);
      if (c.leader_ns == c.ns)
        throw ConfigError("follower.leader_namespace", c.leader_ns,
                          "is this robot's own namespace (robot.namespace): it would follow itself");
      Section s = f.sub("slot");
      if (!f.has("slot")) throw ConfigError("follower.slot", "", "is required (l_m, phi_deg)");
      c.slot.l = s.required_number("l_m", 0.0, 100.0, true);
      double phi_deg = s.required_number("phi_deg", -360.0, 360.0);
      c.slot.phi = formation::wrap_2pi(phi_deg * kDeg);
      s.done();
      c.mark_spec = resolve(base_dir, f.string("mark_spec", ""));
      c.min_azimuth_margin = f.number("min_azimuth_margin", c.min_azimuth_margin, 0.0, 1.0);
      f.done();
    }
    // A leader may carry a follower section it does not use (a shared template): ignored.
  }

  {
    Section l = top.sub("leader");
    if (c.role == Role::Leader) {
      c.leader_source = l.choice("source", "script", {"script", "cmd_vel"}) == "cmd_vel"
                            ? LeaderSource::CmdVel
                            : LeaderSource::Script;
      c.script_loop = l.boolean("loop", true);
      const auto& lim = c.controller.limits;
      const bool has_script = l.has("script"), has_path = l.has("path");
      if (has_script && has_path)
        throw ConfigError("leader.path", show(l.raw("path")),
                          "and leader.script both give the leader's motion: give one");
      // The scenario's ramps with a path (docs/simulator.md); the limits with a script.
      // (a bound one part in 10^6 wide: --check's 9 digits may round the limit itself up)
      c.leader_accel = std::min(lim.a_max, l.number("accel_m_s2",
                                                    has_path ? std::min(0.25, lim.a_max) : lim.a_max,
                                                    0.0, lim.a_max * (1 + 1e-6), true));
      c.leader_alpha = std::min(
          lim.alpha_max,
          kDeg * l.number("alpha_deg_s2",
                          (has_path ? std::min(60 * kDeg, lim.alpha_max) : lim.alpha_max) / kDeg,
                          0.0, lim.alpha_max / kDeg * (1 + 1e-6), true));
      if (c.leader_source == LeaderSource::Script && has_path) {
        c.script = config_yaml::read_path(l.raw("path"), "leader.path", lim, c.period);
      } else if (c.leader_source == LeaderSource::Script) {
        YAML::Node segs = l.raw("script");
        if (!has_script || !segs.IsSequence() || segs.size() == 0)
          throw ConfigError("leader.script", show(segs),
                            "must be a non-empty list of {v, omega, duration_s} (or give "
                            "leader.path, the scenario's segments) when leader.source is script");
        for (std::size_t i = 0; i < segs.size(); ++i) {
          Section s(segs[i], "leader.script[" + std::to_string(i) + "]");
          ScriptSegment seg;
          seg.v = s.number("v", 0.0, lim.v_min, lim.v_max);
          seg.omega = s.number("omega", 0.0, -lim.omega_max, lim.omega_max);
          seg.duration = s.required_number("duration_s", 0.0, kInf, true);
          s.done();
          c.script.push_back(seg);
        }
      } else {
        l.seen("script");
        l.seen("path");
      }
      l.done();
    }
  }

  {
    const bool has_cams = top.has("cameras");
    YAML::Node cams = top.raw("cameras");
    if (has_cams && !cams.IsSequence()) throw ConfigError("cameras", show(cams), "must be a list");
    // Each camera gets a detector and a capture thread: a list of thousands (within the
    // 1 MiB file) would exhaust memory before the first period.
    constexpr std::size_t kMaxCameras = 16;
    if (has_cams && cams.size() > kMaxCameras)
      throw ConfigError("cameras", std::to_string(cams.size()) + " cameras",
                        "at most " + std::to_string(kMaxCameras));
    if (has_cams) {
      for (std::size_t i = 0; i < cams.size(); ++i) {
        std::string p = "cameras[" + std::to_string(i) + "]";
        Section s(cams[i], p);
        CameraConfig cam;
        cam.name = s.string("name", "cam" + std::to_string(i));
        if (!s.has("source")) throw ConfigError(p + ".source", "", "is required");
        cam.source = s.string("source", "");
        if (!config_yaml::read_dds_source(p + ".source", cam.source)) {  // dds:<topic>, issue 25
          cam.source = resolve(base_dir, cam.source);
          if (cam.source.empty()) throw ConfigError(p + ".source", "", "must name a device, file or pattern");
          check_image_pattern(p + ".source", cam.source);
        }
        if (!s.has("camera_info")) throw ConfigError(p + ".camera_info", "", "is required");
        cam.camera_info = resolve(base_dir, s.string("camera_info", ""));
        require_file(p + ".camera_info", cam.camera_info);
        Section m = s.sub("mount");
        cam.mount.x = m.number("x_m", 0.0, -10.0, 10.0);
        cam.mount.y = m.number("y_m", 0.0, -10.0, 10.0);
        cam.mount.yaw = formation::wrap_pi(m.number("yaw_deg", 0.0, -360.0, 360.0) * kDeg);
        if (m.has("pitch_deg")) {
          const double pd = m.number("pitch_deg", 0.0, -80.0, 80.0);
          if (std::abs(pd) >= 80.0) {
            std::ostringstream v;
            v << pd;
            throw ConfigError(m.key("pitch_deg"), v.str(),
                              "must be in (-80, 80) (degrees below the horizontal, positive looks down)");
          }
          cam.mount.pitch = pd * kDeg;
        }
        m.done();
        cam.width = s.integer("width", 0, 0, 10000);
        cam.height = s.integer("height", 0, 0, 10000);
        s.done();
        c.cameras.push_back(cam);
      }
    }
    if (c.role == Role::Follower) {
      if (c.cameras.empty())
        throw ConfigError("cameras", show(cams), "a follower needs at least one camera");
      if (c.mark_spec.empty())
        throw ConfigError("follower.mark_spec", "", "is required (the mark sidecar JSON)");
      require_file("follower.mark_spec", c.mark_spec);
    }
  }

  {
    Section d = top.sub("drive");
    DriveConfig& dc = c.drive;
    dc.driver = d.string("driver", dc.driver);
    if (dc.driver.empty()) throw ConfigError("drive.driver", "", "must name a driver");
    dc.wheel_radius = d.number("wheel_radius_m", dc.wheel_radius, 0.0, 5.0, true);
    dc.wheel_separation = d.number("wheel_separation_m", dc.wheel_separation, 0.0, 10.0, true);
    dc.max_wheel_speed = d.number("max_wheel_turns_s", dc.max_wheel_speed, 0.0, 1000.0, true);
    d.pair("direction", dc.direction, -1.0, 1.0);
    for (int i = 0; i < 2; ++i)
      if (dc.direction[i] != 1.0 && dc.direction[i] != -1.0)
        throw ConfigError("drive.direction[" + std::to_string(i) + "]",
                          Section::fmt(dc.direction[i]), "must be 1 or -1");
    dc.port = resolve(base_dir, d.string("port", dc.port));
    dc.baud = d.integer("baud", dc.baud, 1200, 4000000);
    d.int_pair("axes", dc.axes, 0, 1);
    dc.checksum = d.boolean("checksum", dc.checksum);
    // H1 (drivers), issue 22 item 5: 0 used to mean "leave the ODrive's watchdog alone",
    // accepted silently; the watchdog is what stops the motors when this process or the
    // cable dies, so it must be set. Same for the feedback timeout below.
    dc.watchdog_timeout = d.number("watchdog_timeout_s", dc.watchdog_timeout, 0.0, 60.0, true);
    {
      Section cs = d.sub("can");
      dc.can_interface = cs.choice("interface", dc.can_interface, {"socketcan", "slcan"});
      dc.can_channel = cs.string("channel", dc.can_channel);
      if (dc.can_interface == "slcan") dc.can_channel = resolve(base_dir, dc.can_channel);
      dc.can_bitrate = cs.integer("bitrate", dc.can_bitrate, 10000, 1000000);
      cs.done();
    }
    d.int_pair("node_ids", dc.node_ids, 0, 63);
    if (dc.node_ids[0] == dc.node_ids[1] && d.has("node_ids"))
      throw ConfigError("drive.node_ids", show(d.node()["node_ids"]),
                        "the two wheels need different node ids");
    dc.heartbeat_timeout = d.number("heartbeat_timeout_s", dc.heartbeat_timeout, 0.0, 60.0, true);
    dc.error_exit_after = d.number("error_exit_s", dc.error_exit_after, 0.0, 3600.0);
    dc.retry_initial = d.number("retry_initial_s", dc.retry_initial, 0.0, 60.0, true);
    dc.retry_max = d.number("retry_max_s", dc.retry_max, dc.retry_initial, 600.0);
    if (d.has("options")) {
      dc.options = YAML::Clone(d.raw("options"));
      if (!dc.options.IsMap())
        throw ConfigError("drive.options", show(dc.options), "must be a mapping");
    } else {
      d.seen("options");
    }
    d.done();
    if ((dc.driver == "odrive_ascii") && dc.port.empty())
      throw ConfigError("drive.port", "", "is required for driver odrive_ascii");
    // The ODrive's watchdog is fed once per period: a timeout under two periods trips it
    // on the first late period.
    if (dc.driver == "odrive_ascii" && dc.watchdog_timeout < 2.0 * c.period)
      throw ConfigError("drive.watchdog_timeout_s", Section::fmt(dc.watchdog_timeout),
                        "must be at least twice robot.period_s (" + Section::fmt(c.period) +
                            ")");
    // Also the ASCII driver's wait for its state queries' replies (one group per period).
    if ((dc.driver == "odrive_can" || dc.driver == "odrive_ascii") &&
        dc.heartbeat_timeout < 2.0 * c.period)
      throw ConfigError("drive.heartbeat_timeout_s", Section::fmt(dc.heartbeat_timeout),
                        "must be at least twice robot.period_s (" + Section::fmt(c.period) +
                            "): heartbeats are read once per period");
  }

  {
    Section s = top.sub("safety");
    auto& sc = c.safety;
    sc.leader_lost_timeout = s.number("leader_lost_timeout_s", sc.leader_lost_timeout, 0.0, 60.0);
    sc.velocity_stale = s.number("velocity_stale_s", sc.velocity_stale, 0.0, 600.0, true);
    sc.require_leader_velocity = s.boolean("require_leader_velocity", sc.require_leader_velocity);
    sc.cmd_vel_timeout = s.number("cmd_vel_timeout_s", sc.cmd_vel_timeout, 0.0, 60.0, true);
    s.done();
  }

  {
    Section s = top.sub("communication");
    auto& cc = c.comm;
    cc.enabled = s.boolean("enabled", cc.enabled);
    cc.domain = s.integer("domain", cc.domain, 0, 232);
    cc.cyclone_config = resolve(base_dir, s.string("cyclone_config", ""));
    if (!cc.cyclone_config.empty()) {
      // Cyclone reads the file itself, and an empty, unreadable or non-XML one left it on
      // its defaults (every interface, multicast): refuse those here.
      std::string xml;
      try {
        xml = formation::read_text_file(cc.cyclone_config);
      } catch (const formation::Error& e) {
        throw ConfigError("communication.cyclone_config", cc.cyclone_config,
                          std::string(e.what()).substr(cc.cyclone_config.size() + 2));
      }
      const std::string problem = xml_problem(xml, "CycloneDDS");
      if (!problem.empty())
        throw ConfigError("communication.cyclone_config", cc.cyclone_config,
                          "not a Cyclone DDS XML file: " + problem);
    }
    cc.threshold_v = s.number("threshold_v", cc.threshold_v, 0.0, 10.0);
    cc.threshold_omega = s.number("threshold_omega", cc.threshold_omega, 0.0, 10.0);
    cc.republish_interval = s.number("republish_interval_s", cc.republish_interval, 0.0, 600.0, true);
    cc.lifespan = s.number("lifespan_s", cc.lifespan, 0.0, 600.0, true);
    cc.liveliness_lease = s.number("liveliness_lease_s", cc.liveliness_lease, 0.0, 600.0, true);
    cc.max_incoming_v = s.number("max_incoming_v", cc.max_incoming_v, 0.0, 100.0, true);
    cc.max_incoming_omega = s.number("max_incoming_omega", cc.max_incoming_omega, 0.0, 100.0, true);
    // --- H3 (DDS): stamp tolerance and DDS Security ---
    cc.max_stamp_skew = s.number("max_stamp_skew_s", cc.max_stamp_skew, 0.0, 60.0, true);
    {
      Section ss = s.sub("security");
      auto& sec = cc.security;
      sec.enabled = ss.boolean("enabled", sec.enabled);
      auto file = [&](const char* k, std::string& out) {
        out = resolve(base_dir, ss.string(k, ""));
        if (!sec.enabled) return;
        if (out.empty())
          throw ConfigError(ss.key(k), "", "is required when communication.security.enabled");
        if (!file_exists(out)) throw ConfigError(ss.key(k), out, "file not found");
      };
      file("identity_ca", sec.identity_ca);
      file("identity_certificate", sec.identity_certificate);
      file("private_key", sec.private_key);
      file("permissions_ca", sec.permissions_ca);
      file("governance", sec.governance);
      file("permissions", sec.permissions);
      sec.plugin_dir = resolve(base_dir, ss.string("plugin_dir", FORMATION_DDS_SECURITY_DIR));
      if (sec.enabled && !file_exists(sec.plugin_dir + "/libdds_security_auth.so"))
        throw ConfigError(ss.key("plugin_dir"), sec.plugin_dir,
                          "has no libdds_security_auth.so (Debian: libddsc0debian ships them)");
      ss.done();
    }
    // --- end H3 ---
    cc.share_plan = s.boolean("share_plan", cc.share_plan);  // H5 (plans), issue 23
    config_yaml::read_ros_topics(s, cc);                      // issue 26
    s.done();
    if (cc.lifespan <= cc.republish_interval)
      throw ConfigError("communication.lifespan_s", Section::fmt(cc.lifespan),
                        "must exceed communication.republish_interval_s (" +
                            Section::fmt(cc.republish_interval) +
                            "), or a late joiner may find no sample");
    if (c.role == Role::Follower && c.safety.require_leader_velocity && !cc.enabled)
      throw ConfigError("safety.require_leader_velocity", "true",
                        "needs communication.enabled: the leader's velocity comes over DDS "
                        "(or set it to false to assume a still leader)");
    if (c.role == Role::Leader && c.leader_source == LeaderSource::CmdVel && !cc.enabled)
      throw ConfigError("leader.source", "cmd_vel", "needs communication.enabled");
    if (c.role == Role::Follower && c.safety.velocity_stale <= cc.republish_interval)
      throw ConfigError("safety.velocity_stale_s", Section::fmt(c.safety.velocity_stale),
                        "must exceed communication.republish_interval_s (" +
                            Section::fmt(cc.republish_interval) + ")");
  }

  {
    Section s = top.sub("log");
    c.log.path = resolve(base_dir, s.string("path", c.log.path));
    c.log.flush_interval = s.number("flush_interval_s", c.log.flush_interval, 0.0, 60.0);
    s.done();
  }
  c.recording = config_yaml::read_recording(top.sub("recording"), base_dir);  // issue 26

  config_yaml::check_sources(c);  // issue 25
  top.done();
  return c;
}

RobotConfig load_config(const std::string& path) {
  std::string text;
  try {
    text = formation::read_text_file(path);  // a regular file of at most 1 MiB
  } catch (const formation::Error& e) {
    throw ConfigError("--config", path, std::string(e.what()).substr(path.size() + 2));
  }
  // Relative paths in the file are relative to the file, and resolved to absolute ones
  // (what --check prints, and what a service with another working directory needs).
  std::string dir = ".";
  auto slash = path.find_last_of('/');
  if (slash != std::string::npos) dir = path.substr(0, slash == 0 ? 1 : slash);
  if (char* abs = ::realpath(dir.c_str(), nullptr)) {
    dir = abs;
    std::free(abs);
  }
  RobotConfig c = parse_config(text, dir);
  c.source_path = path;
  return c;
}

void check_log_path(const std::string& path) {
  if (path == "-") return;
  const auto bad = [&](const std::string& why) { throw ConfigError("log.path", path, why); };
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    // A FIFO would block the loop once no one reads it; a directory or device fails.
    if (S_ISDIR(st.st_mode)) bad("is a directory; name a file in it");
    if (!S_ISREG(st.st_mode) && path != "/dev/null")
      bad("is a device, FIFO or socket; name a regular file (or \"-\" for stdout)");
    const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0) bad(std::string("cannot be written: ") + std::strerror(errno));
    ::close(fd);
    return;
  }
  if (errno != ENOENT) bad(std::strerror(errno));
  // It will be created: its directory must exist and take a new file.
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash == 0 ? 1 : slash);
  if (::stat(dir.c_str(), &st) != 0) bad("its directory " + dir + " does not exist");
  if (!S_ISDIR(st.st_mode)) bad(dir + " is not a directory");
  // Permission bits do not tell (root passes them, /proc refuses anyway): create the
  // file for real and remove it again.
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOCTTY | O_CLOEXEC, 0644);
  if (fd < 0) bad("cannot be created: " + std::string(std::strerror(errno)));
  ::close(fd);
  ::unlink(path.c_str());
}

std::string to_yaml(const RobotConfig& c) {
  using namespace YAML;
  Emitter e;
  e.SetDoublePrecision(9);
  e << BeginMap;
  e << Key << "robot" << Value << BeginMap << Key << "id" << Value << c.id << Key << "namespace"
    << Value << c.ns << Key << "role" << Value << to_string(c.role) << Key << "period_s" << Value
    << c.period << Key << "duration_s" << Value << c.duration << Key << "clock" << Value
    << config_yaml::clock_name(c.clock) << EndMap;
  const auto& l = c.controller.limits;
  e << Key << "limits" << Value << BeginMap << Key << "v_min" << Value << l.v_min << Key << "v_max"
    << Value << l.v_max << Key << "omega_max" << Value << l.omega_max << Key << "a_max" << Value
    << l.a_max << Key << "alpha_max" << Value << l.alpha_max << EndMap;
  config_yaml::write_controller(e, c);
  if (c.role == Role::Follower) {
    e << Key << "follower" << Value << BeginMap << Key << "leader_id" << Value << c.leader_id
      << Key << "leader_namespace" << Value << c.leader_ns << Key << "slot" << Value << BeginMap
      << Key << "l_m" << Value << c.slot.l << Key << "phi_deg" << Value
      << c.slot.phi / kDeg << EndMap << Key << "mark_spec" << Value << c.mark_spec << Key
      << "min_azimuth_margin" << Value << c.min_azimuth_margin << EndMap;
    e << Key << "cameras" << Value << BeginSeq;
    for (const auto& cam : c.cameras) {
      e << BeginMap << Key << "name" << Value << cam.name << Key << "source" << Value << cam.source
        << Key << "camera_info" << Value << cam.camera_info << Key << "mount" << Value << Flow
        << BeginMap << Key << "x_m" << Value << cam.mount.x << Key << "y_m" << Value << cam.mount.y
        << Key << "yaw_deg" << Value << cam.mount.yaw / kDeg;
      if (cam.mount.pitch) e << Key << "pitch_deg" << Value << *cam.mount.pitch / kDeg;
      e << EndMap << Key << "width" << Value
        << cam.width << Key << "height" << Value << cam.height << EndMap;
    }
    e << EndSeq;
  } else {
    e << Key << "leader" << Value << BeginMap << Key << "source" << Value
      << (c.leader_source == LeaderSource::CmdVel ? "cmd_vel" : "script") << Key << "loop"
      << Value << c.script_loop << Key << "accel_m_s2" << Value << c.leader_accel << Key
      << "alpha_deg_s2" << Value << c.leader_alpha / kDeg << Key << "script" << Value << BeginSeq;
    for (const auto& s : c.script)
      e << Flow << BeginMap << Key << "v" << Value << s.v << Key << "omega" << Value << s.omega
        << Key << "duration_s" << Value << s.duration << EndMap;
    e << EndSeq << EndMap;
  }
  const auto& d = c.drive;
  e << Key << "drive" << Value << BeginMap << Key << "driver" << Value
    << (c.dry_run ? std::string("null") : d.driver) << Key << "wheel_radius_m" << Value
    << d.wheel_radius << Key << "wheel_separation_m" << Value << d.wheel_separation << Key
    << "max_wheel_turns_s" << Value << d.max_wheel_speed << Key << "direction" << Value << Flow
    << BeginSeq << d.direction[0] << d.direction[1] << EndSeq << Key << "port" << Value << d.port
    << Key << "baud" << Value << d.baud << Key << "axes" << Value << Flow << BeginSeq << d.axes[0]
    << d.axes[1] << EndSeq << Key << "checksum" << Value << d.checksum << Key
    << "watchdog_timeout_s" << Value << d.watchdog_timeout << Key << "can" << Value << Flow
    << BeginMap << Key << "interface" << Value << d.can_interface << Key << "channel" << Value
    << d.can_channel << Key << "bitrate" << Value << d.can_bitrate << EndMap << Key << "node_ids"
    << Value << Flow << BeginSeq << d.node_ids[0] << d.node_ids[1] << EndSeq << Key
    << "heartbeat_timeout_s" << Value << d.heartbeat_timeout << Key << "error_exit_s" << Value
    << d.error_exit_after << Key << "retry_initial_s" << Value << d.retry_initial << Key
    << "retry_max_s" << Value << d.retry_max;
  if (d.options.IsDefined() && d.options.IsMap()) e << Key << "options" << Value << d.options;
  e << EndMap;
  const auto& s = c.safety;
  e << Key << "safety" << Value << BeginMap << Key << "leader_lost_timeout_s" << Value
    << s.leader_lost_timeout << Key << "velocity_stale_s" << Value << s.velocity_stale << Key
    << "require_leader_velocity" << Value << s.require_leader_velocity << Key
    << "cmd_vel_timeout_s" << Value << s.cmd_vel_timeout << EndMap;
  const auto& m = c.comm;
  e << Key << "communication" << Value << BeginMap << Key << "enabled" << Value << m.enabled << Key
    << "domain" << Value << m.domain << Key << "cyclone_config" << Value << m.cyclone_config << Key
    << "threshold_v" << Value << m.threshold_v << Key << "threshold_omega" << Value
    << m.threshold_omega << Key << "republish_interval_s" << Value << m.republish_interval << Key
    << "lifespan_s" << Value << m.lifespan << Key << "liveliness_lease_s" << Value
    << m.liveliness_lease << Key << "max_incoming_v" << Value << m.max_incoming_v << Key
    << "max_incoming_omega" << Value << m.max_incoming_omega << Key << "max_stamp_skew_s"
    << Value << m.max_stamp_skew << Key << "security" << Value << BeginMap << Key << "enabled"
    << Value << m.security.enabled << Key << "identity_ca" << Value << m.security.identity_ca
    << Key << "identity_certificate" << Value << m.security.identity_certificate << Key
    << "private_key" << Value << m.security.private_key << Key << "permissions_ca" << Value
    << m.security.permissions_ca << Key << "governance" << Value << m.security.governance << Key
    << "permissions" << Value << m.security.permissions << Key << "plugin_dir" << Value
    << m.security.plugin_dir << EndMap << Key << "share_plan" << Value << m.share_plan;
  config_yaml::emit_ros_topics(e, m);
  e << EndMap;
  e << Key << "log" << Value << BeginMap << Key << "path" << Value << c.log.path << Key
    << "flush_interval_s" << Value << c.log.flush_interval << EndMap;
  config_yaml::emit_recording(e, c.recording);
  e << EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace robot
