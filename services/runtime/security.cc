#include "services/runtime/security.h"

#include <fnmatch.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <openssl/x509_vfy.h>

#include <filesystem>
#include <memory>
#include <stdexcept>

namespace direx {
namespace {

namespace fs = std::filesystem;

std::string openssl_error() {
  std::string text;
  while (const unsigned long code = ERR_get_error()) {
    char buffer[256];
    ERR_error_string_n(code, buffer, sizeof buffer);
    text += (text.empty() ? "" : "; ") + std::string(buffer);
  }
  return text.empty() ? "no detail from OpenSSL" : text;
}

[[noreturn]] void refuse(const std::string& file, const std::string& what) {
  throw std::invalid_argument("security: " + file + ": " + what);
}

struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct StoreFree {
  void operator()(X509_STORE* s) const { X509_STORE_free(s); }
};
struct StoreCtxFree {
  void operator()(X509_STORE_CTX* s) const { X509_STORE_CTX_free(s); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
struct Pkcs7Free {
  void operator()(PKCS7* p) const { PKCS7_free(p); }
};
using Bio = std::unique_ptr<BIO, BioFree>;

Bio open_file(const std::string& path, const char* what) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    refuse(path, std::string("no ") + what +
                     " (make the files with `direx security init DIR`, docs/security.md)");
  }
  Bio bio(BIO_new_file(path.c_str(), "r"));
  if (!bio) refuse(path, std::string("cannot read the ") + what);
  return bio;
}

std::unique_ptr<X509, X509Free> read_certificate(const std::string& path, const char* what) {
  Bio bio = open_file(path, what);
  std::unique_ptr<X509, X509Free> cert(PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr));
  if (!cert) refuse(path, std::string("not a PEM ") + what + ": " + openssl_error());
  return cert;
}

void verify_signed(X509_STORE* store, const std::string& path, const std::string& ca,
                   const char* what) {
  Bio bio = open_file(path, what);
  BIO* content = nullptr;
  std::unique_ptr<PKCS7, Pkcs7Free> p7(SMIME_read_PKCS7(bio.get(), &content));
  Bio content_owner(content);
  if (!p7) refuse(path, std::string("not an S/MIME signed ") + what + " file: " + openssl_error());
  Bio out(BIO_new(BIO_s_mem()));
  // PKCS7_TEXT: `security init` signs with `openssl smime -sign -text`, and
  // Fast DDS verifies with the same flag.
  if (PKCS7_verify(p7.get(), nullptr, store, content, out.get(), PKCS7_TEXT) != 1) {
    refuse(path, std::string("the signature of this ") + what +
                     " file does not verify against the CA " + ca +
                     " (changed after signing, or signed by another CA): " + openssl_error());
  }
}

std::string file_url(const std::string& path) {
  std::error_code ec;
  const fs::path absolute = fs::absolute(path, ec);
  return "file://" + (ec ? path : absolute.string());
}

}  // namespace

const std::vector<SecurityIdentity>& security_identities() {
  static const std::vector<SecurityIdentity> identities = {
      {"sim",
       {"sensors", "poses", "episodes", "health", "schema"},
       "the simulator: the world's streams"},
      {"controller",
       {"motors", "exploration", "controller_state", "metrics", "parameter_replies", "health",
        "schema"},
       "a driver: homeokinetic controller (answers runtime parameters)"},
      {"player",
       {"motors", "metrics", "sim_control", "health", "schema"},
       "a driver: plays primitives (and pushes the robot in the attractor tour)"},
      {"rl",
       {"motors", "exploration", "metrics", "health", "schema"},
       "a driver: reinforcement learner"},
      {"trainer",
       {"models", "metrics", "options", "health", "schema"},
       "trains models on the streams"},
      {"monitor", {"health", "schema"}, "recorder and topic tools: subscribes only"},
      {"bridge",
       {"sim_control", "options", "parameters", "health", "schema"},
       "the live view bridge: watches, and sends the page's controls (pause/step, primitive, "
       "runtime parameters)"},
      {"launcher", {"sim_control"}, "direx run: reads health, sends the start signal"},
      {"demo",
       {"ping", "pong", "health", "schema"},
       "direx-demo-ping/pong: the transport benchmark"},
      {"replay",
       {"*"},
       "direx-monitor replay: republishes a recording, only in partitions named replay*",
       {"replay*"}},
  };
  return identities;
}

const SecurityIdentity* find_security_identity(std::string_view name) {
  for (const SecurityIdentity& id : security_identities()) {
    if (id.name == name) return &id;
  }
  return nullptr;
}

std::string security_identity_for_service(std::string_view service_name) {
  constexpr std::string_view prefix = "direx-";
  if (service_name.substr(0, prefix.size()) != prefix) return {};
  std::string_view rest = service_name.substr(prefix.size());
  const size_t space = rest.find(' ');
  const std::string_view head = rest.substr(0, space);
  if (head == "monitor") {
    const std::string_view sub = space == std::string_view::npos ? "" : rest.substr(space + 1);
    if (sub == "bridge" || sub == "replay") return std::string(sub);
    return "monitor";
  }
  if (head == "demo-ping" || head == "demo-pong") return "demo";
  return find_security_identity(head) != nullptr ? std::string(head) : std::string();
}

SecurityFiles security_files(const std::string& dir, const std::string& identity) {
  const fs::path d(dir);
  SecurityFiles f;
  f.identity = identity;
  f.ca = (d / "ca.pem").string();
  f.governance = (d / "governance.p7s").string();
  f.certificate = (d / identity / "cert.pem").string();
  f.private_key = (d / identity / "key.pem").string();
  f.permissions = (d / identity / "permissions.p7s").string();
  return f;
}

void check_security_files(const SecurityFiles& f) {
  ERR_clear_error();
  auto ca = read_certificate(f.ca, "CA certificate");
  auto cert = read_certificate(f.certificate, "certificate");
  std::unique_ptr<EVP_PKEY, KeyFree> key;
  {
    Bio bio = open_file(f.private_key, "private key");
    key.reset(PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr));
    if (!key) refuse(f.private_key, "not a PEM private key: " + openssl_error());
  }
  if (X509_check_private_key(cert.get(), key.get()) != 1) {
    refuse(f.private_key, "is not the key of the certificate " + f.certificate);
  }
  std::unique_ptr<X509_STORE, StoreFree> store(X509_STORE_new());
  X509_STORE_add_cert(store.get(), ca.get());
  {
    std::unique_ptr<X509_STORE_CTX, StoreCtxFree> ctx(X509_STORE_CTX_new());
    X509_STORE_CTX_init(ctx.get(), store.get(), cert.get(), nullptr);
    if (X509_verify_cert(ctx.get()) != 1) {
      refuse(f.certificate, std::string("is not signed by the CA ") + f.ca + ": " +
                                X509_verify_cert_error_string(X509_STORE_CTX_get_error(ctx.get())));
    }
  }
  verify_signed(store.get(), f.governance, f.ca, "governance");
  verify_signed(store.get(), f.permissions, f.ca, "permissions");
}

std::vector<std::pair<std::string, std::string>> security_properties(const SecurityFiles& f) {
  const std::string auth = "dds.sec.auth.builtin.PKI-DH.";
  const std::string access = "dds.sec.access.builtin.Access-Permissions.";
  return {
      {"dds.sec.auth.plugin", "builtin.PKI-DH"},
      {auth + "identity_ca", file_url(f.ca)},
      {auth + "identity_certificate", file_url(f.certificate)},
      {auth + "private_key", file_url(f.private_key)},
      {"dds.sec.access.plugin", "builtin.Access-Permissions"},
      {access + "permissions_ca", file_url(f.ca)},
      {access + "governance", file_url(f.governance)},
      {access + "permissions", file_url(f.permissions)},
      {"dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC"},
  };
}

SecurityConfig resolved_security(const SecurityConfig& config, std::string_view service_name) {
  SecurityConfig out = config;
  if (!config.enabled()) return out;
  if (config.dir().empty()) {
    throw std::invalid_argument(
        "security.enabled needs security.dir, the folder `direx security init DIR` made");
  }
  if (out.identity().empty()) out.set_identity(security_identity_for_service(service_name));
  if (out.identity().empty()) {
    throw std::invalid_argument("security: no identity for '" + std::string(service_name) +
                                "'; set security.identity (sim, controller, player, trainer, rl, "
                                "monitor, bridge, launcher, demo, replay)");
  }
  if (find_security_identity(out.identity()) == nullptr) {
    throw std::invalid_argument("security.identity = \"" + out.identity() +
                                "\": not an identity of `direx security init`");
  }
  return out;
}

void check_security_partition(const SecurityConfig& resolved, const std::string& partition) {
  if (!resolved.enabled()) return;
  const SecurityIdentity* id = find_security_identity(resolved.identity());
  if (id == nullptr || id->partitions.empty()) return;
  for (const std::string& pattern : id->partitions) {
    if (fnmatch(pattern.c_str(), partition.c_str(), 0) == 0) return;
  }
  std::string allowed;
  for (const std::string& pattern : id->partitions)
    allowed += (allowed.empty() ? "" : ", ") + pattern;
  throw std::invalid_argument("security.identity = \"" + id->name +
                              "\" publishes only in partitions " + allowed + ", not in '" +
                              partition +
                              "': set e.g. --set partition=replay (and the same partition for "
                              "whoever reads it)");
}

}  // namespace direx
