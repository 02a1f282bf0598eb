// Typed publishers and subscribers over a Bus.
//
//   direx::Publisher<direx::MotorCommand> motors(bus, motors_topic);
//   direx::Subscriber<direx::SensorSample> sensors(bus, sensors_topic,
//       [&](const direx::SensorSample& s, const direx::SampleInfo&) { ... });
//
// A subscriber decodes each sample into a reused message and hands it to the
// callback. A sample that does not decode (foreign or corrupt bytes) is
// dropped and counted, never passed on: a running service never crashes on a
// bad message. An exception out of the callback does not unwind into the bus
// thread: it is counted ("callback_error.<topic>") and reported as the
// component's fault (Counters::report_fault), which stops its service with exit 1.
#pragma once

#include <atomic>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <utility>

#include "services/runtime/bus.h"
#include "services/runtime/counters.h"

namespace direx {

template <class Msg>
class Publisher {
 public:
  Publisher(Bus& bus, const TopicSpec& topic, const WriterOptions& options = {})
      : writer_(bus.create_writer(topic, options)) {}
  bool publish(const Msg& message) { return writer_->write(message); }
  Writer& writer() { return *writer_; }

 private:
  std::unique_ptr<Writer> writer_;
};

template <class Msg>
class Subscriber {
 public:
  using Callback = std::function<void(const Msg&, const SampleInfo&)>;

  // `counters`, if given, receives "bad_payload.<topic>" increments.
  Subscriber(Bus& bus, const TopicSpec& topic, Callback on_message, Counters* counters = nullptr)
      : state_(std::make_shared<State>()) {
    state_->on_message = std::move(on_message);
    if (counters != nullptr) {
      state_->bad_counter = &(*counters)["bad_payload." + topic.name];
      state_->error_counter = &(*counters)["callback_error." + topic.name];
      state_->counters = counters;
    }
    state_->topic = topic.name;
    std::weak_ptr<State> weak = state_;
    reader_ = bus.create_reader(topic, [weak](const RawSample& raw) {
      if (auto state = weak.lock()) state->deliver(raw);
    });
  }
  ~Subscriber() { reader_.reset(); }

  Subscriber(const Subscriber&) = delete;
  Subscriber& operator=(const Subscriber&) = delete;

  uint64_t received() const { return state_->received.load(); }
  uint64_t bad_payloads() const { return state_->bad.load(); }
  Reader& reader() { return *reader_; }

 private:
  struct State {
    std::mutex mutex;  // one delivery at a time: `scratch` is reused
    Msg scratch;
    Callback on_message;
    std::atomic<uint64_t> received{0};
    std::atomic<uint64_t> bad{0};
    std::atomic<uint64_t>* bad_counter = nullptr;
    std::atomic<uint64_t>* error_counter = nullptr;
    Counters* counters = nullptr;
    std::string topic;

    void deliver(const RawSample& raw) {
      std::lock_guard<std::mutex> lock(mutex);
      scratch.Clear();
      if (!raw.valid ||
          !scratch.ParseFromArray(raw.payload.data(), static_cast<int>(raw.payload.size()))) {
        bad.fetch_add(1);
        if (bad_counter != nullptr) bad_counter->fetch_add(1);
        return;
      }
      received.fetch_add(1);
      try {
        on_message(scratch, raw.info);
      } catch (const std::exception& e) {
        if (error_counter != nullptr) error_counter->fetch_add(1);
        if (counters != nullptr) counters->report_fault("on a '" + topic + "' sample: " + e.what());
      }
    }
  };
  std::shared_ptr<State> state_;
  std::unique_ptr<Reader> reader_;
};

}  // namespace direx
