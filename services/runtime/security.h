// DDS Security for direx participants (docs/security.md): Fast DDS 2.9's
// built-in plugins, PKI-DH authentication, Access-Permissions access control
// and AES-GCM-GMAC encryption, configured through participant properties from
// the files `direx security init DIR` makes:
//
//   DIR/ca.pem                    the CA (identity and permissions CA)
//   DIR/ca/ca.key.pem             its key (only `security init` uses it)
//   DIR/governance.p7s            the domain rules, signed by the CA
//   DIR/<identity>/cert.pem       the identity's certificate (CN=direx-<identity>)
//   DIR/<identity>/key.pem        its private key
//   DIR/<identity>/permissions.p7s  what it may publish and subscribe, signed
//
// The identities and what each may publish are one table (security_identities),
// from which `security init` writes the permissions.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "direx/idl/experiment.pb.h"

namespace direx {

// One identity of a secured run and the topics it may publish (any
// identity may subscribe to every topic).
struct SecurityIdentity {
  std::string name;                    // "sim"
  std::vector<std::string> publishes;  // topic names ("*" = every topic)
  std::string role;                    // for the docs and `security init`'s listing
  // The partitions it may publish in (fnmatch patterns, as the permissions
  // say); empty = any ("*").
  std::vector<std::string> partitions = {};
};

// sim, controller, player, trainer, rl, monitor, bridge, launcher, demo, replay.
const std::vector<SecurityIdentity>& security_identities();
// The identity of that name, or null.
const SecurityIdentity* find_security_identity(std::string_view name);

// The identity a service uses by default, from its name: "direx-sim" -> "sim",
// "direx-monitor bridge" -> "bridge", other "direx-monitor ..." -> "monitor",
// "direx-launcher" -> "launcher", "direx-demo-ping"/"-pong" -> "demo"; "" if
// none fits.
std::string security_identity_for_service(std::string_view service_name);

struct SecurityFiles {
  std::string identity;
  std::string ca;
  std::string certificate;
  std::string private_key;
  std::string governance;
  std::string permissions;
};

// The files of `identity` under `dir`.
SecurityFiles security_files(const std::string& dir, const std::string& identity);

// Checks, before Fast DDS sees them, that every file is there and that the
// certificate, the governance and the permissions are signed by the CA and
// the key belongs to the certificate. Throws std::invalid_argument naming the
// file and what is wrong with it (a tampered permissions file: "does not
// verify against the CA").
void check_security_files(const SecurityFiles& files);

// The Fast DDS participant properties that turn on the three plugins.
std::vector<std::pair<std::string, std::string>> security_properties(const SecurityFiles& files);

// The security of a process of a run: the spec's security with the identity
// filled in (from `service_name` when the spec names none). Throws
// std::invalid_argument if security is on and the dir or identity is missing
// or unknown. Returns the spec's config unchanged when security is off.
SecurityConfig resolved_security(const SecurityConfig& config, std::string_view service_name);

// With security on, throws std::invalid_argument when the resolved identity may
// not publish in `partition` (the replay identity publishes only in partitions
// named replay*: a replay never reaches a live run's robots); names the fix.
void check_security_partition(const SecurityConfig& resolved, const std::string& partition);

}  // namespace direx
