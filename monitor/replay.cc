#include "monitor/replay.h"

#include <google/protobuf/descriptor.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <stdexcept>
#include <thread>

#include "monitor/mcap_reader.h"

namespace direx::monitor {

std::uint32_t RobotIdOf(std::string_view payload) {
  // Field 1 as a varint is tag 0x08; by direx convention it comes first.
  std::size_t pos = 0;
  if (payload.empty() || static_cast<unsigned char>(payload[0]) != 0x08) return 0;
  ++pos;
  std::uint64_t value = 0;
  for (int shift = 0; pos < payload.size() && shift < 64; shift += 7) {
    const auto byte = static_cast<unsigned char>(payload[pos++]);
    value |= static_cast<std::uint64_t>(byte & 0x7F) << shift;
    if ((byte & 0x80) == 0) return static_cast<std::uint32_t>(value);
  }
  return 0;
}

namespace {

TopicSpec SpecOf(const mcap::Channel& channel, const mcap::Schema* schema) {
  TopicSpec spec;
  spec.name = channel.topic;
  spec.type = schema != nullptr ? schema->name : "";
  const auto get = [&](const char* key) {
    const auto it = channel.metadata.find(key);
    return it == channel.metadata.end() ? std::string() : it->second;
  };
  const std::string qos = get("qos");
  spec.qos = qos.empty() ? Qos::kStream : qos_from_string(qos);
  if (const std::string keyed = get("keyed"); !keyed.empty()) {
    spec.keyed = keyed == "true";
  } else if (const auto* d =
                 google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(
                     spec.type)) {
    const auto* key = d->FindFieldByNumber(1);
    spec.keyed = key != nullptr && key->name() == "robot_id" &&
                 key->type() == google::protobuf::FieldDescriptor::TYPE_UINT32;
  }
  spec.exclusive_ownership = get("exclusive_ownership") == "true";
  return spec;
}

}  // namespace

ReplayStats Replay(Bus& bus, const std::string& path, const ReplayOptions& options,
                   const std::function<bool()>& should_stop) {
  if (!(options.rate > 0)) throw std::invalid_argument("replay: rate must be > 0");
  mcap::Reader reader(path);
  ReplayStats stats;
  std::map<std::uint16_t, std::unique_ptr<Writer>> writers;
  std::map<std::uint16_t, bool> excluded;
  const auto wall0 = std::chrono::steady_clock::now();
  std::uint64_t t0 = 0, last = 0;
  bool first = true;
  struct Stop {};
  try {
    const mcap::ScanResult scan = reader.Scan(
        [&](const mcap::Channel& channel, const mcap::Schema* schema, const mcap::MessageView& m) {
          if (should_stop && should_stop()) throw Stop{};
          auto ex = excluded.find(channel.id);
          if (ex == excluded.end()) {
            const auto in = [&](const std::vector<std::string>& v) {
              return std::find(v.begin(), v.end(), channel.topic) != v.end();
            };
            const bool skip = schema == nullptr || in(options.exclude) ||
                              (!options.topics.empty() && !in(options.topics));
            ex = excluded.emplace(channel.id, skip).first;
            if (!skip) {
              auto writer = bus.create_writer(SpecOf(channel, schema));
              if (options.min_readers > 0) {
                writer->wait_for_readers(options.min_readers,
                                         std::chrono::milliseconds(static_cast<int64_t>(
                                             options.wait_for_readers_s * 1e3)));
              }
              writers[channel.id] = std::move(writer);
            }
          }
          if (ex->second) {
            ++stats.skipped;
            return;
          }
          if (first) {
            t0 = m.log_time;
            first = false;
          }
          last = std::max(last, m.log_time);
          if (!options.as_fast_as_possible && m.log_time > t0) {
            const auto offset = std::chrono::duration<double>(static_cast<double>(m.log_time - t0) *
                                                              1e-9 / options.rate);
            std::this_thread::sleep_until(
                wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(offset));
          }
          Writer& w = *writers[channel.id];
          const bool ok = w.write_serialized(m.data, w.topic().keyed ? RobotIdOf(m.data) : 0);
          ++(ok ? stats.published : stats.failed);
        });
    stats.truncated = !scan.complete;
    stats.stop_reason = scan.stop_reason;
  } catch (const Stop&) {
    stats.stop_reason = "stopped";
  }
  const auto ack =
      std::chrono::milliseconds(static_cast<int64_t>(options.wait_for_acknowledgments_s * 1e3));
  for (auto& [id, w] : writers) w->wait_for_acknowledgments(ack);
  stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  stats.recorded_s = first ? 0.0 : static_cast<double>(last - t0) * 1e-9;
  return stats;
}

}  // namespace direx::monitor
