#pragma once
//! @file config_section.hpp
//! Internal to config.cpp (and the config readers split from it): a YAML mapping being
//! read, with typed getters that name the dotted key, the value and the problem in a
//! ConfigError, and a check that no unknown key (a typo) was left over.

#include <set>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "robot/config.hpp"

namespace robot {
namespace config_yaml {

//! A node as an error shows it: its scalar, or a one-line flow form ("" for none).
std::string show(const YAML::Node& n);
//! `prefix.key` (`key` alone at the top level).
std::string join(const std::string& prefix, const std::string& key);

class Section {
 public:
  //! Throws ConfigError unless `node` is a mapping, null or absent.
  Section(YAML::Node node, std::string path);
  bool has(const std::string& k) const;
  std::string key(const std::string& k) const { return join(path_, k); }
  const std::string& path() const { return path_; }
  //! The node under `k` (check has(k) first: absent keys give a null node).
  YAML::Node raw(const std::string& k);
  void seen(const std::string& k) { seen_.insert(k); }

  //! A number in [lo, hi] ((lo, hi] with lo_open); `def` when absent.
  double number(const std::string& k, double def, double lo, double hi, bool lo_open = false);
  double required_number(const std::string& k, double lo, double hi, bool lo_open = false);
  int integer(const std::string& k, int def, int lo, int hi);
  bool boolean(const std::string& k, bool def);
  std::string string(const std::string& k, const std::string& def);
  //! One of `allowed`.
  std::string choice(const std::string& k, const std::string& def,
                     const std::vector<std::string>& allowed);
  //! A two-element list of numbers (left, right), each in [lo, hi]; `out` kept when absent.
  void pair(const std::string& k, double out[2], double lo, double hi);
  void int_pair(const std::string& k, int out[2], int lo, int hi);
  Section sub(const std::string& k) { return Section(raw(k), key(k)); }

  //! Throws ConfigError for the first key no getter asked for.
  void done() const;
  const YAML::Node& node() const { return node_; }

  static std::string fmt(double v);

 private:
  double check(const std::string& k, double v, const std::string& shown, double lo, double hi,
               bool lo_open);

  YAML::Node node_;
  std::string path_;
  std::set<std::string> seen_;
};

}  // namespace config_yaml
}  // namespace robot
