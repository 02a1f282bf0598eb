#include "deploy/security/security_cli.h"

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "services/runtime/process.h"
#include "services/runtime/security.h"

namespace direx::security {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string FindOpenssl() {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "/usr/bin:/bin");
  std::string d;
  while (std::getline(dirs, d, ':')) {
    const fs::path candidate = fs::path(d.empty() ? "." : d) / "openssl";
    if (access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return {};
}

// Runs openssl with `args`; "" or an error naming the command and its output.
std::string Openssl(const std::string& openssl, const std::vector<std::string>& args) {
  Process p(openssl, args);
  const auto code = p.wait_exit(120s);
  if (code && *code == 0) return {};
  std::string command = "openssl";
  for (const std::string& a : args) command += " " + a;
  return "`" + command + "` failed (exit " + (code ? std::to_string(*code) : "timeout") +
         "): " + p.stderr_text();
}

std::string Utc(std::time_t t) {
  std::tm utc{};
  gmtime_r(&t, &utc);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%S", &utc);
  return buffer;
}

// Every domain a direx participant may use (Fast DDS refuses 233 and above).
constexpr const char* kDomains =
    "<domains><id_range><min>0</min><max>232</max></id_range></domains>";

// Authentication required for every participant, access control at join,
// discovery, liveliness and every RTPS message encrypted; every topic's data
// encrypted and read and write access controlled.
std::string GovernanceXml() {
  std::ostringstream x;
  x << R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <domain_access_rules>
    <domain_rule>
      )"
    << kDomains << R"(
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
)";
  return x.str();
}

// One grant: publish the identity's topics in its partitions (any when it
// names none), subscribe to every topic in any partition of any direx domain;
// everything else denied.
std::string PermissionsXml(const SecurityIdentity& id, const std::string& not_before,
                           const std::string& not_after) {
  std::ostringstream x;
  x << R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <permissions>
    <grant name="direx-)"
    << id.name << R"(">
      <subject_name>CN=direx-)"
    << id.name << R"(</subject_name>
      <validity>
        <not_before>)"
    << not_before << "</not_before>\n        <not_after>" << not_after << R"(</not_after>
      </validity>
      <allow_rule>
        )"
    << kDomains << "\n        <publish>\n          <topics>\n";
  for (const std::string& t : id.publishes) x << "            <topic>" << t << "</topic>\n";
  x << "          </topics>\n          <partitions>";
  if (id.partitions.empty()) x << "<partition>*</partition>";
  for (const std::string& p : id.partitions) x << "<partition>" << p << "</partition>";
  x << R"(</partitions>
        </publish>
        <subscribe>
          <topics><topic>*</topic></topics>
          <partitions><partition>*</partition></partitions>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
)";
  return x.str();
}

bool Write(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  return static_cast<bool>(out << text) && static_cast<bool>(out.flush());
}

}  // namespace

std::string InitSecurityDir(const std::string& dir_text, int days, bool force) {
  const std::string openssl = FindOpenssl();
  if (openssl.empty()) {
    return "no openssl command on PATH (deploy/install.sh installs it: apt-get install openssl)";
  }
  if (days <= 0 || days > 36500) return "--days " + std::to_string(days) + ": must be in 1..36500";
  const fs::path dir = fs::absolute(dir_text).lexically_normal();
  std::error_code ec;
  if (fs::exists(dir / "ca.pem", ec) && !force) {
    return dir.string() + " already holds a CA (ca.pem); use --force to make new files";
  }
  fs::create_directories(dir / "ca", ec);
  if (ec) return "cannot create " + (dir / "ca").string() + ": " + ec.message();
  chmod((dir / "ca").c_str(), 0700);
  const std::string ca_key = (dir / "ca" / "ca.key.pem").string();
  const std::string ca = (dir / "ca.pem").string();
  const std::string days_text = std::to_string(days);
  // EC P-256 keys, ECDSA-SHA256 signatures: what Fast DDS's PKI-DH accepts.
  const std::vector<std::string> keygen = {
      "genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out"};
  auto key_args = [&](const std::string& out) {
    std::vector<std::string> a = keygen;
    a.push_back(out);
    return a;
  };
  std::string error = Openssl(openssl, key_args(ca_key));
  if (error.empty()) {
    error = Openssl(openssl, {"req", "-x509", "-new", "-key", ca_key, "-sha256", "-days", days_text,
                              "-subj", "/CN=direx CA", "-out", ca});
  }
  if (!error.empty()) return error;
  auto sign = [&](const fs::path& xml, const fs::path& out) {
    return Openssl(openssl, {"smime", "-sign", "-text", "-in", xml.string(), "-out", out.string(),
                             "-signer", ca, "-inkey", ca_key});
  };
  if (!Write(dir / "governance.xml", GovernanceXml())) return "cannot write governance.xml";
  error = sign(dir / "governance.xml", dir / "governance.p7s");
  if (!error.empty()) return error;
  const std::time_t now = std::time(nullptr);
  const std::string not_before = Utc(now - 24 * 3600);
  const std::string not_after = Utc(now + static_cast<std::time_t>(days) * 24 * 3600);
  int serial = 1;
  for (const SecurityIdentity& id : security_identities()) {
    const fs::path d = dir / id.name;
    fs::create_directories(d, ec);
    if (ec) return "cannot create " + d.string() + ": " + ec.message();
    const std::string key = (d / "key.pem").string(), csr = (d / "cert.csr").string();
    error = Openssl(openssl, key_args(key));
    if (error.empty()) {
      error = Openssl(openssl,
                      {"req", "-new", "-key", key, "-subj", "/CN=direx-" + id.name, "-out", csr});
    }
    if (error.empty()) {
      error = Openssl(openssl, {"x509", "-req", "-in", csr, "-CA", ca, "-CAkey", ca_key,
                                "-set_serial", std::to_string(++serial), "-days", days_text,
                                "-sha256", "-out", (d / "cert.pem").string()});
    }
    fs::remove(csr, ec);
    if (error.empty() && !Write(d / "permissions.xml", PermissionsXml(id, not_before, not_after))) {
      error = "cannot write " + (d / "permissions.xml").string();
    }
    if (error.empty()) error = sign(d / "permissions.xml", d / "permissions.p7s");
    if (!error.empty()) return error;
    chmod(key.c_str(), 0600);
  }
  chmod(ca_key.c_str(), 0600);
  return {};
}

SecurityCli::SecurityCli(CLI::App& app) {
  security_ = app.add_subcommand("security", "DDS Security: the files of a secured run");
  security_->require_subcommand(1);
  init_ = security_->add_subcommand(
      "init",
      "Make a CA, a certificate and key per component (sim, controller, player, trainer, rl, "
      "monitor, bridge, launcher), the signed governance and each component's signed "
      "permissions in DIR (openssl); a spec then sets security { enabled: true dir: \"DIR\" }");
  init_->add_option("dir", dir_, "Folder for the files")->required();
  init_->add_option("--days", days_, "Validity of the certificates and permissions (default 3650)");
  init_->add_flag("--force", force_, "Replace the files of an existing folder");
}

bool SecurityCli::parsed() const { return init_->parsed(); }

int SecurityCli::Run() {
  const std::string error = InitSecurityDir(dir_, days_, force_);
  if (!error.empty()) {
    std::cerr << "direx: error: security init: " << error << std::endl;
    return error.find("failed") != std::string::npos ? 1 : 2;
  }
  const fs::path dir = fs::absolute(dir_).lexically_normal();
  std::cout << "direx: security files in " << dir.string() << "\n";
  for (const SecurityIdentity& id : security_identities()) {
    std::string topics;
    for (const std::string& t : id.publishes) topics += (topics.empty() ? "" : ", ") + t;
    if (topics == "*") topics = "every topic";
    std::cout << "  " << id.name << ": publishes " << topics << " (" << id.role << ")\n";
  }
  std::cout << "use it: --set security.enabled=true --set security.dir=" << dir.string()
            << std::endl;
  return 0;
}

std::string PrepareSecureRun(ExperimentSpec& spec) {
  if (!spec.security().enabled()) return {};
  if (spec.security().dir().empty()) {
    return "security.enabled needs security.dir, the folder `direx security init DIR` made";
  }
  spec.mutable_security()->set_dir(fs::absolute(spec.security().dir()).lexically_normal().string());
  spec.mutable_security()->clear_identity();  // each process gets its own
  try {
    check_security_files(security_files(spec.security().dir(), "launcher"));
  } catch (const std::exception& e) {
    return e.what();
  }
  return {};
}

std::string IdentityOfProcess(const ExperimentSpec& spec, const std::string& binary,
                              const std::vector<std::string>& args, std::string* error) {
  std::string name = fs::path(binary).filename().string();
  if (!args.empty()) name += " " + args[0];
  const std::string identity = security_identity_for_service(name);
  if (identity.empty()) {
    *error = "security: no identity for `" + name + "` (identities: sim, controller, player, " +
             "trainer, rl, monitor, bridge)";
    return {};
  }
  try {
    check_security_files(security_files(spec.security().dir(), identity));
  } catch (const std::exception& e) {
    *error = e.what();
    return {};
  }
  return identity;
}

}  // namespace direx::security
