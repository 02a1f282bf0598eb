#include "services/runtime/dds_bus.h"

#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>
#include <fastrtps/utils/md5.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/ContentFilteredTopic.hpp>
#include <fastdds/dds/topic/IContentFilter.hpp>
#include <fastdds/dds/topic/IContentFilterFactory.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>

#include "services/runtime/envelope.h"
#include "services/runtime/rate_gate.h"
#include "services/runtime/security.h"
#include "services/runtime/syscall_shim.h"

namespace direx {
namespace {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using eprosima::fastrtps::Duration_t;

constexpr uint32_t kEnvelopeBytes = kEnvelopeHeaderBytes;
constexpr uint32_t kTypicalPayloadBytes = 512;  // per-slot size; slots grow on demand
constexpr int32_t kMaxInstances = 256;          // robots per keyed topic (fleet >= 64)

// What a writer hands to ProtoTopicType::serialize.
struct Outgoing {
  const google::protobuf::Message* message = nullptr;  // serialize this, or
  std::string_view bytes;                              // send these bytes
  bool envelope = true;  // false: `bytes` are the whole wire payload (fault tests)
  uint32_t key = 0;
};

// What a reader receives from ProtoTopicType::deserialize.
struct Incoming {
  std::string payload;  // protobuf bytes, or the raw wire bytes if !valid
  bool valid = false;
};

// Tagged union, because Fast DDS hands both to getKey through one void*.
struct SampleData {
  bool outgoing = false;
  Outgoing out;
  Incoming in;
};

uint32_t robot_id_of(const google::protobuf::Message& message) {
  const auto* field = message.GetDescriptor()->FindFieldByNumber(1);
  if (field == nullptr || field->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_UINT32) {
    return 0;
  }
  return message.GetReflection()->GetUInt32(message, field);
}

// One DDS type per protobuf message type. On the wire: CDR_LE encapsulation,
// a uint32 length and the protobuf bytes, i.e. the CDR encoding of
// `struct ProtoEnvelope { sequence<octet> pb; }`, so generic DDS tools can
// still receive the bytes. Decoding into the message happens above the bus
// (topic.h), so that a bad payload is counted instead of dropped by Fast DDS.
class ProtoTopicType : public dds::TopicDataType {
 public:
  ProtoTopicType(const std::string& type_name, bool keyed) {
    setName(type_name.c_str());
    m_typeSize = kEnvelopeBytes + kTypicalPayloadBytes;
    m_isGetKeyDefined = keyed;
    auto_fill_type_object(false);
    auto_fill_type_information(false);
  }

  bool serialize(void* data, rtps::SerializedPayload_t* payload) override {
    const auto& out = static_cast<SampleData*>(data)->out;
    const size_t body = out.message != nullptr ? out.message->ByteSizeLong() : out.bytes.size();
    const size_t total = out.envelope ? kEnvelopeBytes + body : body;
    if (total > payload->max_size) return false;
    uint8_t* d = payload->data;
    if (out.envelope) {
      d[0] = 0x00;
      d[1] = 0x01;  // CDR little endian
      d[2] = d[3] = 0x00;
      const auto length = static_cast<uint32_t>(body);
      std::memcpy(d + 4, &length, 4);
      d += kEnvelopeBytes;
    }
    if (out.message != nullptr) {
      if (!out.message->SerializeToArray(d, static_cast<int>(body))) return false;
    } else if (body > 0) {
      std::memcpy(d, out.bytes.data(), body);
    }
    payload->encapsulation = CDR_LE;
    payload->length = static_cast<uint32_t>(total);
    return true;
  }

  bool deserialize(rtps::SerializedPayload_t* payload, void* data) override {
    auto& in = static_cast<SampleData*>(data)->in;
    std::string_view body;
    in.valid = decode_envelope(payload->data, payload->length, &body);
    if (in.valid) {
      in.payload.assign(body.data(), body.size());
    } else {
      in.payload.assign(reinterpret_cast<const char*>(payload->data), payload->length);
    }
    return true;  // delivered, flagged invalid, counted by the subscriber
  }

  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    return [data]() {
      const auto& out = static_cast<SampleData*>(data)->out;
      const size_t body = out.message != nullptr ? out.message->ByteSizeLong() : out.bytes.size();
      return static_cast<uint32_t>((out.envelope ? kEnvelopeBytes : 0) + body);
    };
  }

  void* createData() override { return new SampleData(); }
  void deleteData(void* data) override { delete static_cast<SampleData*>(data); }

  bool getKey(void* data, rtps::InstanceHandle_t* handle, bool force_md5) override {
    if (!m_isGetKeyDefined) return false;
    const auto* sample = static_cast<SampleData*>(data);
    uint32_t key = 0;
    if (sample->outgoing) {
      key = sample->out.message != nullptr ? robot_id_of(*sample->out.message) : sample->out.key;
    } else {
      key = sample->in.valid ? robot_id_of_bytes(sample->in.payload) : 0;
    }
    const uint8_t be[4] = {static_cast<uint8_t>(key >> 24), static_cast<uint8_t>(key >> 16),
                           static_cast<uint8_t>(key >> 8), static_cast<uint8_t>(key)};
    for (int i = 0; i < 16; ++i) handle->value[i] = 0;
    if (force_md5) {
      MD5 md5;
      md5.init();
      md5.update(be, 4);
      md5.finalize();
      for (int i = 0; i < 16; ++i) handle->value[i] = md5.digest[i];
    } else {
      for (int i = 0; i < 4; ++i) handle->value[i] = be[i];
    }
    return true;
  }

  bool is_bounded() const override { return false; }
  bool is_plain() const override { return false; }
};

Guid to_guid(const rtps::GUID_t& guid) {
  Guid out{};
  std::memcpy(out.data(), guid.guidPrefix.value, 12);
  std::memcpy(out.data() + 12, guid.entityId.value, 4);
  return out;
}

// ReaderOptions::max_rate_hz as a DDS content filter of its own class. Every
// direx participant registers the factory, so a direx writer evaluates the
// filter of each matched reader before it sends: what a decimating reader
// skips costs neither side a delivery (Fast DDS sends the reader a GAP
// instead). Expression "max_rate_hz = %0", the one parameter the rate in Hz.
constexpr const char* kRateFilterClass = "DIREX_RATE";

// Fast DDS's filter interfaces have no virtual destructor; direx deletes its
// filters only as the derived class (delete_content_filter).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnon-virtual-dtor"

class RateFilter final : public dds::IContentFilter {
 public:
  RateFilter(double max_rate_hz, bool keyed) : gate_(max_rate_hz), keyed_(keyed) {}

  bool evaluate(const SerializedPayload& payload, const FilterSampleInfo& info,
                const GUID_t&) const override {
    std::string_view body;
    const uint32_t robot = keyed_ && decode_envelope(payload.data, payload.length, &body)
                               ? robot_id_of_bytes(body)
                               : 0;
    return gate_.pass(to_guid(info.sample_identity.writer_guid()), robot);
  }

 private:
  mutable RateGate gate_;  // evaluate() is const in the interface
  bool keyed_;
};

class RateFilterFactory final : public dds::IContentFilterFactory {
 public:
  ReturnCode_t create_content_filter(const char*, const char*, const dds::TopicDataType* type,
                                     const char*, const ParameterSeq& parameters,
                                     dds::IContentFilter*& instance) override {
    if (parameters.length() != 1 || parameters[0] == nullptr) {
      return ReturnCode_t::RETCODE_BAD_PARAMETER;
    }
    char* end = nullptr;
    const double rate = std::strtod(parameters[0], &end);
    if (end == parameters[0] || *end != '\0' || !(rate > 0) || !std::isfinite(rate)) {
      return ReturnCode_t::RETCODE_BAD_PARAMETER;
    }
    auto* replaced = static_cast<RateFilter*>(instance);  // an update replaces the filter
    instance = new RateFilter(rate, type != nullptr && type->m_isGetKeyDefined);
    delete replaced;
    return ReturnCode_t::RETCODE_OK;
  }

  ReturnCode_t delete_content_filter(const char*, dds::IContentFilter* instance) override {
    delete static_cast<RateFilter*>(instance);
    return ReturnCode_t::RETCODE_OK;
  }
};

#pragma GCC diagnostic pop

// Never destroyed: a participant that outlives static destruction (a
// process that exits without deleting its bus) still calls into it.
RateFilterFactory& rate_filter_factory() {
  static auto* factory = new RateFilterFactory;
  return *factory;
}

Duration_t seconds(double s) {
  const auto whole = static_cast<int32_t>(s);
  return Duration_t(whole, static_cast<uint32_t>((s - whole) * 1e9));
}

// The DDS policies behind each named profile. Readers of streams keep a
// deeper history than writers: the writer's depth bounds what a reliable
// repair can resend, the reader's absorbs bursts while its callback runs.
struct Policies {
  bool reliable = true;
  bool transient_local = false;
  int32_t writer_depth = 16;
  int32_t reader_depth = 256;
  double liveliness_lease_s = 0;  // 0 = infinite
};

// Streams and commands are transient local too: a reader that matches a
// writer a moment after the writer matched it (discovery is per direction)
// still gets the samples written in between, so a lock-step loop loses
// nothing at start-up. A late joiner gets at most the writer's depth per robot.
// Commands keep as deep a history as streams: with keep-last, a reliable
// writer overwrites samples that a slow reader has not acknowledged yet (a
// depth of 4 lost motor commands of a 64-robot run in the recorder).
Policies policies_of(Qos qos) {
  switch (qos) {
    case Qos::kStream:
      return {true, true, 1024, 1024, 0};
    case Qos::kCommand:
      return {true, true, 1024, 1024, 0.5};
    case Qos::kLatched:
      return {true, true, 1, 1, 0};
    case Qos::kBulk:
      return {true, true, 1, 1, 0};
  }
  return {};
}

template <class EndpointQos>
void apply_common(EndpointQos& q, const TopicSpec& topic, int32_t depth) {
  const Policies p = policies_of(topic.qos);
  q.reliability().kind =
      p.reliable ? dds::RELIABLE_RELIABILITY_QOS : dds::BEST_EFFORT_RELIABILITY_QOS;
  q.durability().kind =
      p.transient_local ? dds::TRANSIENT_LOCAL_DURABILITY_QOS : dds::VOLATILE_DURABILITY_QOS;
  q.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = depth;
  q.resource_limits().max_instances = topic.keyed ? kMaxInstances : 1;
  q.resource_limits().max_samples_per_instance = depth;
  q.resource_limits().max_samples = (topic.keyed ? kMaxInstances : 1) * depth;
  q.resource_limits().allocated_samples = std::min(64, q.resource_limits().max_samples);
  // Protobuf sizes vary: never PREALLOCATED (a reader with too small slots
  // drops samples silently; specs/fastdds.md section 2).
  q.endpoint().history_memory_policy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  q.ownership().kind =
      topic.exclusive_ownership ? dds::EXCLUSIVE_OWNERSHIP_QOS : dds::SHARED_OWNERSHIP_QOS;
}

class DdsBus;

// The number of matched remote endpoints, set by a match callback and waited on.
class MatchCount {
 public:
  void set(int32_t count) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      matched_ = static_cast<size_t>(std::max(0, count));
    }
    cv_.notify_all();
  }
  size_t get() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return matched_;
  }
  bool wait(size_t count, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return matched_ >= count; });
  }

 private:
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  size_t matched_ = 0;
};

class DdsWriter;
class DdsReader;

// The bus's own live endpoints, guarded by the bus's entity mutex.
struct LocalRegistry {
  std::mutex mutex;
  std::set<const DdsWriter*> writers;
  std::set<const DdsReader*> readers;
};

class DdsWriter final : public Writer, public dds::DataWriterListener {
 public:
  DdsWriter(TopicSpec topic, LocalRegistry* registry)
      : topic_(std::move(topic)), registry_(registry) {
    sample_.outgoing = true;
  }

  // Called with the registry's mutex held.
  void attach(dds::Publisher* publisher, dds::DataWriter* writer) {
    publisher_ = publisher;
    writer_ = writer;
    registry_->writers.insert(this);
  }

  ~DdsWriter() override {
    if (writer_ == nullptr) return;
    std::lock_guard<std::mutex> lock(registry_->mutex);
    registry_->writers.erase(this);
    publisher_->delete_datawriter(writer_);
  }

  bool write(const google::protobuf::Message& message) override {
    std::lock_guard<std::mutex> lock(write_mutex_);
    sample_.out = Outgoing{&message, {}, true, 0};
    return writer_->write(&sample_);
  }

  bool write_serialized(std::string_view bytes, uint32_t key, bool envelope) override {
    std::lock_guard<std::mutex> lock(write_mutex_);
    sample_.out = Outgoing{nullptr, bytes, envelope, key};
    return writer_->write(&sample_);
  }

  size_t matched_readers() const override { return matched_.get(); }

  bool wait_for_readers(size_t count, std::chrono::milliseconds timeout) override {
    return matched_.wait(count, timeout);
  }

  bool wait_for_acknowledgments(std::chrono::milliseconds timeout) override {
    return writer_->wait_for_acknowledgments(seconds(static_cast<double>(timeout.count()) / 1e3)) ==
           ReturnCode_t::RETCODE_OK;
  }

  const TopicSpec& topic() const override { return topic_; }

  void on_publication_matched(dds::DataWriter*,
                              const dds::PublicationMatchedStatus& status) override {
    matched_.set(status.current_count);
  }

 private:
  TopicSpec topic_;
  LocalRegistry* registry_;
  dds::Publisher* publisher_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  std::mutex write_mutex_;
  SampleData sample_;
  MatchCount matched_;
};

class DdsReader final : public Reader, public dds::DataReaderListener {
 public:
  DdsReader(TopicSpec topic, RawCallback on_sample, LocalRegistry* registry)
      : topic_(std::move(topic)), on_sample_(std::move(on_sample)), registry_(registry) {}

  // Called with the registry's mutex held.
  void attach(dds::Subscriber* subscriber, dds::DataReader* reader,
              dds::DomainParticipant* participant, dds::ContentFilteredTopic* filtered) {
    subscriber_ = subscriber;
    reader_ = reader;
    participant_ = participant;
    filtered_ = filtered;
    registry_->readers.insert(this);
  }

  ~DdsReader() override {
    if (reader_ == nullptr) return;
    std::lock_guard<std::mutex> lock(registry_->mutex);
    registry_->readers.erase(this);
    reader_->set_listener(nullptr);
    subscriber_->delete_datareader(reader_);
    if (filtered_ != nullptr) participant_->delete_contentfilteredtopic(filtered_);
  }

  size_t matched_writers() const override { return matched_.get(); }
  uint64_t lost_writers() const override { return lost_.load(); }

  bool wait_for_writers(size_t count, std::chrono::milliseconds timeout) override {
    return matched_.wait(count, timeout);
  }

  const TopicSpec& topic() const override { return topic_; }

  void on_data_available(dds::DataReader* reader) override {
    std::lock_guard<std::mutex> lock(take_mutex_);
    dds::SampleInfo info;
    while (reader->take_next_sample(&sample_, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;  // dispose / unregister notifications
      RawSample raw;
      raw.topic = topic_.name;
      raw.type = topic_.type;
      raw.payload = sample_.in.payload;
      raw.valid = sample_.in.valid;
      raw.info.source_time_ns = info.source_timestamp.to_ns();
      raw.info.reception_time_ns = info.reception_timestamp.to_ns();
      raw.info.writer = to_guid(info.sample_identity.writer_guid());
      raw.info.writer_sequence = info.sample_identity.sequence_number().to64long();
      on_sample_(raw);
    }
  }

  void on_subscription_matched(dds::DataReader*,
                               const dds::SubscriptionMatchedStatus& status) override {
    if (status.current_count_change < 0)
      lost_ += static_cast<uint64_t>(-status.current_count_change);
    matched_.set(status.current_count);
  }

 private:
  TopicSpec topic_;
  RawCallback on_sample_;
  LocalRegistry* registry_;
  dds::Subscriber* subscriber_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  dds::DomainParticipant* participant_ = nullptr;
  dds::ContentFilteredTopic* filtered_ = nullptr;  // ReaderOptions::max_rate_hz
  std::mutex take_mutex_;
  SampleData sample_;
  MatchCount matched_;
  std::atomic<uint64_t> lost_{0};
};

template <class Info>
DiscoveredEndpoint endpoint_of(const Info& info, bool is_writer) {
  DiscoveredEndpoint e;
  e.topic = info.topicName().to_string();
  e.type = info.typeName().to_string();
  e.is_writer = is_writer;
  e.reliable = info.m_qos.m_reliability.kind == dds::RELIABLE_RELIABILITY_QOS;
  e.transient_local = info.m_qos.m_durability.kind != dds::VOLATILE_DURABILITY_QOS;
  e.exclusive_ownership = info.m_qos.m_ownership.kind == dds::EXCLUSIVE_OWNERSHIP_QOS;
  e.keyed = info.topicKind() == rtps::WITH_KEY;
  e.guid = to_guid(info.guid());
  return e;
}

class DdsBus final : public Bus, public dds::DomainParticipantListener {
 public:
  explicit DdsBus(const DdsOptions& options) : options_(options) {
    // Links the gettid cache into every program with a DDS participant.
    static const bool shim = SyscallShimActive();
    (void)shim;
    auto* factory = dds::DomainParticipantFactory::get_instance();
    dds::DomainParticipantQos qos;
    if (std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE") != nullptr) {
      // An explicit Fast DDS XML profile replaces direx's transport set-up.
      factory->load_profiles();
      factory->get_default_participant_qos(qos);
    } else {
      qos = participant_qos(resolved_network(options.network), options.super_client);
    }
    qos.name(options.participant_name.empty() ? "direx" : options.participant_name);
    if (options.security.enabled()) {
      const SecurityFiles files =
          security_files(options.security.dir(), options.security.identity());
      check_security_files(files);  // a clear error before Fast DDS's own
      for (const auto& [name, value] : security_properties(files)) {
        qos.properties().properties().emplace_back(name, value);
      }
    }
    if (!options.network.discovery_server().empty() &&
        std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE")) {
      // Fast DDS turns the profile's SIMPLE participants into discovery-server clients.
      setenv("ROS_DISCOVERY_SERVER", options.network.discovery_server().c_str(), 1);
    }
    participant_ =
        factory->create_participant(options.domain_id, qos, this, dds::StatusMask::none());
    if (participant_ == nullptr && options.security.enabled()) {
      throw std::runtime_error("DDS Security refused the participant of identity '" +
                               options.security.identity() + "' (files under " +
                               options.security.dir() + "; see the Fast DDS log above)");
    }
    if (participant_ == nullptr) {
      throw std::runtime_error("cannot create a DDS participant on domain " +
                               std::to_string(options.domain_id) +
                               " (valid domains are 0..232; see the Fast DDS log above)");
    }
    dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
    dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
    if (!options.partition.empty()) {
      pub_qos.partition().push_back(options.partition.c_str());
      sub_qos.partition().push_back(options.partition.c_str());
    }
    // Before any writer exists: a writer filters for the readers it matches
    // only with the factory of their filter class (ReaderOptions).
    if (participant_->register_content_filter_factory(kRateFilterClass, &rate_filter_factory()) !=
        ReturnCode_t::RETCODE_OK) {
      throw std::runtime_error("cannot register the DDS rate filter");
    }
    publisher_ = participant_->create_publisher(pub_qos);
    subscriber_ = participant_->create_subscriber(sub_qos);
    if (publisher_ == nullptr || subscriber_ == nullptr) {
      throw std::runtime_error("cannot create DDS publisher/subscriber");
    }
  }

  ~DdsBus() override {
    {
      std::lock_guard<std::mutex> lock(discovery_mutex_);
      discovery_callbacks_.clear();
    }
    participant_->set_listener(nullptr);
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }

  std::unique_ptr<Writer> create_writer(const TopicSpec& topic,
                                        const WriterOptions& options) override {
    auto writer = std::make_unique<DdsWriter>(topic, &registry_);
    std::lock_guard<std::mutex> lock(registry_.mutex);
    dds::Topic* dds_topic = topic_for(topic);
    dds::DataWriterQos q = dds::DATAWRITER_QOS_DEFAULT;
    apply_common(q, topic, policies_of(topic.qos).writer_depth);
    // Synchronous: write() sends before it returns, the lowest latency for a
    // lock-step loop. Asynchronous: a Fast DDS thread sends what has queued up,
    // several samples per datagram, for high-rate fan-out (docs/runtime.md).
    q.publish_mode().kind =
        options.asynchronous ? dds::ASYNCHRONOUS_PUBLISH_MODE : dds::SYNCHRONOUS_PUBLISH_MODE;
    q.ownership_strength().value = static_cast<uint32_t>(std::max(0, options.ownership_strength));
    const Policies p = policies_of(topic.qos);
    if (p.liveliness_lease_s > 0) {
      q.liveliness().kind = dds::AUTOMATIC_LIVELINESS_QOS;
      q.liveliness().lease_duration = seconds(p.liveliness_lease_s);
      q.liveliness().announcement_period = seconds(p.liveliness_lease_s / 3);
    }
    // Faster repair than the 3 s default heartbeat.
    q.reliable_writer_qos().times.heartbeatPeriod = seconds(0.1);
    dds::DataWriter* w = publisher_->create_datawriter(dds_topic, q, writer.get(),
                                                       dds::StatusMask::publication_matched());
    if (w == nullptr && options_.security.enabled()) {
      throw std::runtime_error("cannot create DDS writer on topic " + topic.name +
                               ": the permissions of identity '" + options_.security.identity() +
                               "' do not allow publishing it (docs/security.md)");
    }
    if (w == nullptr) throw std::runtime_error("cannot create DDS writer on topic " + topic.name);
    writer->attach(publisher_, w);
    return writer;
  }

  std::unique_ptr<Reader> create_reader(const TopicSpec& topic, RawCallback on_sample,
                                        const ReaderOptions& options) override {
    if (!(options.max_rate_hz >= 0) || !std::isfinite(options.max_rate_hz)) {
      throw std::invalid_argument("reader of topic " + topic.name + ": max_rate_hz " +
                                  std::to_string(options.max_rate_hz) +
                                  " (allowed: 0 = every sample, or a finite rate > 0)");
    }
    auto reader = std::make_unique<DdsReader>(topic, std::move(on_sample), &registry_);
    std::lock_guard<std::mutex> lock(registry_.mutex);
    dds::Topic* dds_topic = topic_for(topic);
    dds::TopicDescription* description = dds_topic;
    dds::ContentFilteredTopic* filtered = nullptr;
    if (options.max_rate_hz > 0) {
      char rate[32];
      std::snprintf(rate, sizeof rate, "%.17g", options.max_rate_hz);
      filtered = participant_->create_contentfilteredtopic(
          topic.name + "/max_rate_" + std::to_string(++filtered_topics_), dds_topic,
          "max_rate_hz = %0", {rate}, kRateFilterClass);
      if (filtered == nullptr) {
        throw std::runtime_error("cannot create the rate filter of topic " + topic.name);
      }
      description = filtered;
    }
    dds::DataReaderQos q = dds::DATAREADER_QOS_DEFAULT;
    apply_common(q, topic, policies_of(topic.qos).reader_depth);
    dds::DataReader* r = subscriber_->create_datareader(
        description, q, reader.get(),
        dds::StatusMask::data_available() << dds::StatusMask::subscription_matched());
    if (r == nullptr && filtered != nullptr) participant_->delete_contentfilteredtopic(filtered);
    if (r == nullptr && options_.security.enabled()) {
      throw std::runtime_error("cannot create DDS reader on topic " + topic.name +
                               ": the permissions of identity '" + options_.security.identity() +
                               "' do not allow subscribing to it (docs/security.md)");
    }
    if (r == nullptr) throw std::runtime_error("cannot create DDS reader on topic " + topic.name);
    reader->attach(subscriber_, r, participant_, filtered);
    return reader;
  }

  std::vector<DiscoveredEndpoint> discovered_endpoints() const override {
    std::lock_guard<std::mutex> lock(discovery_mutex_);
    std::vector<DiscoveredEndpoint> out;
    for (const auto& [guid, endpoint] : endpoints_) out.push_back(endpoint);
    return out;
  }

  void on_discovery(std::function<void(const DiscoveredEndpoint&)> on_endpoint) override {
    std::lock_guard<std::mutex> lock(discovery_mutex_);
    for (const auto& [guid, endpoint] : endpoints_) on_endpoint(endpoint);
    discovery_callbacks_.push_back(std::move(on_endpoint));
  }

  std::vector<LocalEndpoint> local_endpoints() const override {
    std::lock_guard<std::mutex> lock(registry_.mutex);
    std::vector<LocalEndpoint> out;
    for (const DdsWriter* w : registry_.writers)
      out.push_back({w->topic().name, true, w->matched_readers()});
    for (const DdsReader* r : registry_.readers)
      out.push_back({r->topic().name, false, r->matched_writers()});
    return out;
  }

  std::string_view kind() const override { return "dds"; }

  // DomainParticipantListener.
  void on_participant_discovery(dds::DomainParticipant*,
                                rtps::ParticipantDiscoveryInfo&& info) override {
    std::lock_guard<std::mutex> lock(discovery_mutex_);
    participant_names_[info.info.m_guid.guidPrefix] = info.info.m_participantName.to_string();
  }

  void on_publisher_discovery(dds::DomainParticipant*, rtps::WriterDiscoveryInfo&& info) override {
    DiscoveredEndpoint e = endpoint_of(info.info, true);
    e.ownership_strength = static_cast<int32_t>(info.info.m_qos.m_ownershipStrength.value);
    note(e, info.info.guid().guidPrefix,
         info.status == rtps::WriterDiscoveryInfo::DISCOVERED_WRITER ||
             info.status == rtps::WriterDiscoveryInfo::CHANGED_QOS_WRITER);
  }

  void on_subscriber_discovery(dds::DomainParticipant*, rtps::ReaderDiscoveryInfo&& info) override {
    note(endpoint_of(info.info, false), info.info.guid().guidPrefix,
         info.status == rtps::ReaderDiscoveryInfo::DISCOVERED_READER ||
             info.status == rtps::ReaderDiscoveryInfo::CHANGED_QOS_READER);
  }

 private:
  void note(DiscoveredEndpoint e, const rtps::GuidPrefix_t& prefix, bool alive) {
    std::lock_guard<std::mutex> lock(discovery_mutex_);
    auto name = participant_names_.find(prefix);
    if (name != participant_names_.end()) e.participant_name = name->second;
    if (!alive) {
      endpoints_.erase(e.guid);
      return;
    }
    endpoints_[e.guid] = e;
    for (const auto& callback : discovery_callbacks_) callback(e);
  }

  static dds::DomainParticipantQos participant_qos(const NetworkConfig& net, bool super_client) {
    dds::DomainParticipantQos qos = dds::PARTICIPANT_QOS_DEFAULT;
    auto& transport = qos.transport();
    transport.use_builtin_transports = false;
    if (!net.disable_shm()) {
      auto shm = std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>();
      shm->segment_size(net.shm_segment_bytes());
      shm->port_queue_capacity(8192);
      transport.user_transports.push_back(shm);
    }
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->sendBufferSize = net.udp_buffer_bytes();
    udp->receiveBufferSize = net.udp_buffer_bytes();
    for (const auto& address : net.interfaces()) udp->interfaceWhiteList.emplace_back(address);
    transport.user_transports.push_back(udp);
    transport.send_socket_buffer_size = net.udp_buffer_bytes();
    transport.listen_socket_buffer_size = net.udp_buffer_bytes();

    auto& builtin = qos.wire_protocol().builtin;
    builtin.discovery_config.leaseDuration = seconds(net.participant_lease_s());
    builtin.discovery_config.leaseDuration_announcementperiod =
        seconds(net.participant_lease_s() / 4);
    for (const auto& peer : net.initial_peers()) {
      rtps::Locator_t locator;
      const auto colon = peer.find(':');
      const std::string address = peer.substr(0, colon);
      if (!eprosima::fastrtps::rtps::IPLocator::setIPv4(locator, address)) {
        throw std::invalid_argument("network.initial_peers: not an IPv4 address: '" + peer + "'");
      }
      if (colon != std::string::npos)
        locator.port = static_cast<uint32_t>(std::stoul(peer.substr(colon + 1)));
      builtin.initialPeersList.push_back(locator);
    }
    if (!net.discovery_server().empty()) {
      // Server id 0 (its GUID prefix follows from the position, as for
      // ROS_DISCOVERY_SERVER); the default port is 11811.
      eprosima::fastdds::rtps::RemoteServerList_t servers;
      if (!eprosima::fastdds::rtps::load_environment_server_info(net.discovery_server(), servers)) {
        throw std::invalid_argument("network.discovery_server: not ip:port: '" +
                                    net.discovery_server() + "'");
      }
      builtin.discovery_config.discoveryProtocol = super_client
                                                       ? rtps::DiscoveryProtocol_t::SUPER_CLIENT
                                                       : rtps::DiscoveryProtocol_t::CLIENT;
      builtin.discovery_config.m_DiscoveryServers = servers;
    }
    return qos;
  }

  dds::Topic* topic_for(const TopicSpec& topic) {
    if (auto it = topics_.find(topic.name); it != topics_.end()) {
      if (it->second->get_type_name() != topic.type) {
        throw std::invalid_argument("topic '" + topic.name + "' already carries type " +
                                    it->second->get_type_name() + ", not " + topic.type);
      }
      return it->second;
    }
    if (participant_->find_type(topic.type).empty()) {
      dds::TypeSupport type(new ProtoTopicType(topic.type, topic.keyed));
      if (type.register_type(participant_) != ReturnCode_t::RETCODE_OK) {
        throw std::runtime_error("cannot register DDS type " + topic.type);
      }
    }
    dds::Topic* t = participant_->create_topic(topic.name, topic.type, dds::TOPIC_QOS_DEFAULT);
    if (t == nullptr) throw std::runtime_error("cannot create DDS topic " + topic.name);
    topics_[topic.name] = t;
    return t;
  }

  DdsOptions options_;
  dds::DomainParticipant* participant_ = nullptr;
  dds::Publisher* publisher_ = nullptr;
  dds::Subscriber* subscriber_ = nullptr;
  // Entity creation and deletion (its mutex), and the live endpoints.
  mutable LocalRegistry registry_;
  std::map<std::string, dds::Topic*> topics_;
  uint64_t filtered_topics_ = 0;  // names of the readers' rate filters

  mutable std::mutex discovery_mutex_;
  std::map<Guid, DiscoveredEndpoint> endpoints_;
  std::map<rtps::GuidPrefix_t, std::string> participant_names_;
  std::vector<std::function<void(const DiscoveredEndpoint&)>> discovery_callbacks_;
};

}  // namespace

NetworkConfig resolved_network(const NetworkConfig& network) {
  NetworkConfig net = network;
  if (net.interfaces().empty()) net.add_interfaces("127.0.0.1");
  if (net.shm_segment_bytes() == 0) net.set_shm_segment_bytes(32u << 20);
  if (net.udp_buffer_bytes() == 0) net.set_udp_buffer_bytes(4u << 20);
  if (net.participant_lease_s() <= 0) net.set_participant_lease_s(5.0);
  return net;
}

std::unique_ptr<Bus> make_dds_bus(const DdsOptions& options) {
  return std::make_unique<DdsBus>(options);
}

}  // namespace direx
