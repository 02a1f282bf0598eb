// Fast DDS 2.9 implementation of the direx Bus.
//
// Network safety by default: a participant uses shared memory plus UDPv4 on
// the loopback interface only (interface whitelist 127.0.0.1), so discovery
// multicast never leaves the machine. A deployment that spans hosts names the
// interfaces and peers explicitly (NetworkConfig), or uses the standard Fast
// DDS environment (ROS_DISCOVERY_SERVER; FASTRTPS_DEFAULT_PROFILES_FILE, which
// then replaces the direx transport configuration entirely).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "direx/idl/experiment.pb.h"
#include "services/runtime/bus.h"

namespace direx {

struct DdsOptions {
  uint32_t domain_id = 0;        // 0..232; use 0..101 for parallel runs on one host
  std::string participant_name;  // shown by discovery tools
  std::string partition;         // applied to every writer and reader; empty = none
  NetworkConfig network;
  // DDS Security (services/runtime/security.h): when enabled, the identity's
  // files are checked (std::invalid_argument naming the bad file) and the
  // participant authenticates, is access-controlled and encrypts. The
  // identity must be set (resolved_security).
  SecurityConfig security;
  // With network.discovery_server: a super-client learns every endpoint the
  // server knows (the topic tools, the recorder); a plain client only those
  // that match its own.
  bool super_client = false;
};

// Creates a participant. Throws std::runtime_error (naming the domain and the
// reason) if Fast DDS refuses it, std::invalid_argument for bad security files.
std::unique_ptr<Bus> make_dds_bus(const DdsOptions& options);

// Resolves the network defaults: loopback only, 32 MiB SHM segment, 4 MiB UDP
// buffers, 5 s participant lease.
NetworkConfig resolved_network(const NetworkConfig& network);

}  // namespace direx
