#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "monitor/mcap_reader.h"
#include "monitor/mcap_writer.h"

namespace direx::monitor::mcap {
namespace {

namespace fs = std::filesystem;

struct Received {
  std::string topic;
  std::string schema_name;
  std::uint32_t sequence;
  std::uint64_t log_time;
  std::uint64_t publish_time;
  std::string data;
};

class McapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("direx_mcap_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  static std::string Payload(int i) {
    return "payload-" + std::to_string(i) + std::string(static_cast<std::size_t>(i % 7), 'x');
  }

  static std::vector<Received> ScanAll(Reader& reader, ScanResult* result) {
    std::vector<Received> out;
    *result = reader.Scan([&](const Channel& c, const Schema* s, const MessageView& m) {
      out.push_back(
          {c.topic, s ? s->name : "", m.sequence, m.log_time, m.publish_time, std::string(m.data)});
    });
    return out;
  }

  static std::string ReadFile(const std::string& path) {
    std::string out(fs::file_size(path), '\0');
    std::FILE* f = std::fopen(path.c_str(), "rb");
    EXPECT_NE(f, nullptr) << path;
    if (f == nullptr) return {};
    EXPECT_EQ(std::fread(out.data(), 1, out.size(), f), out.size());
    std::fclose(f);
    return out;
  }
  static void WriteFile(const std::string& path, std::string_view bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }

  fs::path dir_;
};

TEST_F(McapTest, RoundTripThroughScanAndIndex) {
  const std::string path = Path("round.mcap");
  {
    WriterOptions options;
    options.chunk_size = 512;  // many chunks
    Writer writer(path, options);
    const auto s1 = writer.AddSchema("direx.A", "protobuf", std::string("\x0a\x00", 2));
    const auto s2 = writer.AddSchema("direx.B", "protobuf", "bb");
    EXPECT_EQ(writer.AddSchema("direx.A", "protobuf", std::string("\x0a\x00", 2)), s1);
    const auto a = writer.AddChannel(s1, "sensors", "protobuf", {{"qos", "stream"}});
    const auto b = writer.AddChannel(s2, "motors", "protobuf");
    for (int i = 0; i < 300; ++i) {
      writer.Write(i % 3 == 0 ? b : a, static_cast<std::uint32_t>(i), 1000 + 10 * i, 990 + 10 * i,
                   Payload(i));
    }
    EXPECT_EQ(writer.message_count(), 300u);
    writer.Close();
  }

  Reader reader(path);
  ScanResult result;
  const std::vector<Received> scanned = ScanAll(reader, &result);
  EXPECT_TRUE(result.complete) << result.stop_reason;
  EXPECT_FALSE(result.truncated);
  EXPECT_FALSE(result.corrupt);
  EXPECT_EQ(result.message_count, 300u);
  ASSERT_EQ(scanned.size(), 300u);
  for (int i = 0; i < 300; ++i) {
    const Received& r = scanned[static_cast<std::size_t>(i)];
    EXPECT_EQ(r.topic, i % 3 == 0 ? "motors" : "sensors");
    EXPECT_EQ(r.schema_name, i % 3 == 0 ? "direx.B" : "direx.A");
    EXPECT_EQ(r.sequence, static_cast<std::uint32_t>(i));
    EXPECT_EQ(r.log_time, 1000u + 10u * static_cast<std::uint64_t>(i));
    EXPECT_EQ(r.publish_time, 990u + 10u * static_cast<std::uint64_t>(i));
    EXPECT_EQ(r.data, Payload(i));
  }
  EXPECT_EQ(reader.header().library, "direx-monitor");
  EXPECT_EQ(reader.channels().at(1).metadata.at("qos"), "stream");

  const auto summary = reader.ReadSummary();
  ASSERT_TRUE(summary.has_value());
  ASSERT_TRUE(summary->statistics.has_value());
  EXPECT_EQ(summary->statistics->message_count, 300u);
  EXPECT_EQ(summary->statistics->channel_message_counts.at(1), 200u);
  EXPECT_EQ(summary->statistics->channel_message_counts.at(2), 100u);
  EXPECT_EQ(summary->statistics->message_start_time, 1000u);
  EXPECT_EQ(summary->statistics->message_end_time, 1000u + 10u * 299u);
  EXPECT_EQ(summary->schemas.size(), 2u);
  EXPECT_EQ(summary->channels.size(), 2u);
  EXPECT_GT(summary->chunk_indexes.size(), 5u);
  EXPECT_EQ(summary->statistics->chunk_count, summary->chunk_indexes.size());
  EXPECT_EQ(summary->summary_offsets.size(), 4u);  // schema, channel, statistics, chunk index

  std::vector<Received> indexed;
  const auto n = reader.ReadIndexed([&](const Channel& c, const Schema* s, const MessageView& m) {
    indexed.push_back(
        {c.topic, s ? s->name : "", m.sequence, m.log_time, m.publish_time, std::string(m.data)});
  });
  EXPECT_EQ(n, 300u);
  ASSERT_EQ(indexed.size(), scanned.size());
  for (std::size_t i = 0; i < indexed.size(); ++i) EXPECT_EQ(indexed[i].data, scanned[i].data);
}

TEST_F(McapTest, MessageIndexesPointAtMessages) {
  const std::string path = Path("index.mcap");
  {
    WriterOptions options;
    options.chunk_size = 256;
    Writer writer(path, options);
    const auto s = writer.AddSchema("direx.A", "protobuf", "d");
    const auto a = writer.AddChannel(s, "a", "protobuf");
    const auto b = writer.AddChannel(s, "b", "protobuf");
    for (int i = 0; i < 50; ++i)
      writer.Write(i % 2 ? a : b, 0, 100 + static_cast<std::uint64_t>(i), 0, Payload(i));
  }
  const std::string bytes = ReadFile(path);
  Reader reader(path);
  const auto summary = reader.ReadSummary();
  ASSERT_TRUE(summary.has_value());
  std::size_t indexed_messages = 0;
  auto le = [&](std::size_t at, int n) {
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i)
      v |= static_cast<std::uint64_t>(
               static_cast<unsigned char>(bytes[at + static_cast<std::size_t>(i)]))
           << (8 * i);
    return v;
  };
  for (const ChunkIndex& chunk : summary->chunk_indexes) {
    // Records of the chunk start after 9 + 8 + 8 + 8 + 4 + 4 + 8 bytes.
    const std::size_t records = chunk.chunk_start_offset + 49;
    for (const auto& [channel, offset] : chunk.message_index_offsets) {
      ASSERT_EQ(bytes[offset], 0x07);
      EXPECT_EQ(le(offset + 9, 2), channel);
      const std::uint64_t entries = le(offset + 11, 4) / 16;
      for (std::uint64_t e = 0; e < entries; ++e) {
        const std::uint64_t log_time = le(offset + 15 + 16 * e, 8);
        const std::uint64_t at = le(offset + 15 + 16 * e + 8, 8);
        ASSERT_EQ(bytes[records + at], 0x05);              // a message record
        EXPECT_EQ(le(records + at + 9, 2), channel);       // on this channel
        EXPECT_EQ(le(records + at + 9 + 6, 8), log_time);  // with this log time
        ++indexed_messages;
      }
    }
  }
  EXPECT_EQ(indexed_messages, 50u);
}

TEST_F(McapTest, EmptyFileIsComplete) {
  const std::string path = Path("empty.mcap");
  { Writer writer(path); }
  Reader reader(path);
  ScanResult result;
  EXPECT_TRUE(ScanAll(reader, &result).empty());
  EXPECT_TRUE(result.complete) << result.stop_reason;
  EXPECT_EQ(reader.ReadIndexed([](const Channel&, const Schema*, const MessageView&) {}), 0u);
}

// A writer that is still open (as after kill -9) leaves every flushed message
// readable, and nothing that was not flushed.
TEST_F(McapTest, UnclosedFileHoldsEveryFlushedMessage) {
  const std::string path = Path("open.mcap");
  Writer writer(path);
  const auto s = writer.AddSchema("direx.A", "protobuf", "d");
  const auto c = writer.AddChannel(s, "a", "protobuf");
  for (int i = 0; i < 40; ++i) writer.Write(c, 0, static_cast<std::uint64_t>(i), 0, Payload(i));
  writer.Flush();
  for (int i = 40; i < 45; ++i) writer.Write(c, 0, static_cast<std::uint64_t>(i), 0, Payload(i));

  Reader reader(path);
  ScanResult result;
  const auto got = ScanAll(reader, &result);
  EXPECT_TRUE(result.truncated);
  EXPECT_FALSE(result.complete);
  EXPECT_FALSE(result.corrupt);
  EXPECT_NE(result.stop_reason.find("data end"), std::string::npos) << result.stop_reason;
  ASSERT_EQ(got.size(), 40u);
  EXPECT_EQ(got.back().data, Payload(39));
  EXPECT_FALSE(reader.ReadSummary().has_value());
  EXPECT_THROW(reader.ReadIndexed([](const Channel&, const Schema*, const MessageView&) {}),
               std::runtime_error);
}

// Cut a small file at every byte offset: the scan must deliver exactly the
// messages of the chunks that are complete before the cut, and never fail.
TEST_F(McapTest, TruncatedAtEveryOffsetReadsEveryCompleteChunk) {
  const std::string path = Path("full.mcap");
  std::vector<std::uint64_t> flushed_at;  // file offset after each flush
  {
    Writer writer(path);
    const auto s = writer.AddSchema("direx.A", "protobuf", "schema-bytes");
    const auto c = writer.AddChannel(s, "a", "protobuf");
    for (int i = 0; i < 12; ++i) {
      writer.Write(c, static_cast<std::uint32_t>(i), static_cast<std::uint64_t>(i), 0, Payload(i));
      if (i % 2 == 1) writer.Flush();  // two messages per chunk
    }
  }
  const std::string bytes = ReadFile(path);
  Reader full(path);
  const auto summary = full.ReadSummary();
  ASSERT_TRUE(summary.has_value());
  ASSERT_EQ(summary->chunk_indexes.size(), 6u);

  const std::string cut = Path("cut.mcap");
  for (std::size_t n = 0; n <= bytes.size(); ++n) {
    WriteFile(cut, std::string_view(bytes).substr(0, n));
    if (n < kMagicSize) {
      EXPECT_THROW(Reader r(cut), std::runtime_error) << n;
      continue;
    }
    std::size_t expected = 0;
    for (const ChunkIndex& chunk : summary->chunk_indexes) {
      if (chunk.chunk_start_offset + chunk.chunk_length <= n) expected += 2;
    }
    Reader reader(cut);
    ScanResult result;
    const auto got = ScanAll(reader, &result);
    ASSERT_EQ(got.size(), expected) << "cut at " << n;
    for (std::size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ(got[i].data, Payload(static_cast<int>(i))) << "cut at " << n;
    }
    EXPECT_FALSE(result.corrupt) << "cut at " << n << ": " << result.stop_reason;
    EXPECT_EQ(result.complete, n == bytes.size()) << "cut at " << n;
    EXPECT_EQ(result.truncated, n != bytes.size()) << "cut at " << n;
    EXPECT_LE(result.last_complete_record_end, n);
  }
}

TEST_F(McapTest, CorruptChunkIsReportedNotDelivered) {
  const std::string path = Path("corrupt.mcap");
  {
    Writer writer(path);
    const auto c = writer.AddChannel(writer.AddSchema("direx.A", "protobuf", "d"), "a", "protobuf");
    writer.Write(c, 0, 1, 1, "first");
    writer.Flush();
    writer.Write(c, 0, 2, 2, "second");
  }
  std::string bytes = ReadFile(path);
  const auto at = bytes.find("second");
  ASSERT_NE(at, std::string::npos);
  bytes[at] = 'S';
  WriteFile(path, bytes);
  Reader reader(path);
  ScanResult result;
  const auto got = ScanAll(reader, &result);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].data, "first");
  EXPECT_TRUE(result.corrupt);
  EXPECT_NE(result.stop_reason.find("CRC"), std::string::npos) << result.stop_reason;
}

TEST_F(McapTest, RejectsNonMcapAndBadCalls) {
  const std::string path = Path("not.mcap");
  WriteFile(path, "hello, this is not an mcap file");
  try {
    Reader reader(path);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not.mcap"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Reader(Path("missing.mcap")), std::runtime_error);
  EXPECT_THROW(Writer(Path("no/such/dir/x.mcap")), std::runtime_error);

  Writer writer(Path("w.mcap"));
  EXPECT_THROW(writer.Write(7, 0, 0, 0, "x"), std::invalid_argument);
  EXPECT_THROW(writer.AddChannel(3, "t", "protobuf"), std::invalid_argument);
  writer.Close();
  EXPECT_THROW(writer.AddSchema("a", "b", "c"), std::logic_error);
}

// Found by the fuzzer (tests/fuzz/regressions/mcap/): a cleanly closed file
// whose header record announces 2^64 - 1 bytes. ReadIndexed read the header
// with that length and threw std::length_error (not the documented
// std::runtime_error), which ended the process; the scan stops cleanly.
TEST_F(McapTest, AHeaderLengthPastTheEndIsAnErrorNotACrash) {
  const std::string path = Path("long_header.mcap");
  {
    Writer writer(path);
    const auto s = writer.AddSchema("direx.A", "protobuf", "d");
    const auto c = writer.AddChannel(s, "a", "protobuf");
    writer.Write(c, 0, 1, 0, Payload(1));
    writer.Close();
  }
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(kMagicSize) + 1);  // the header's length
    const std::string huge(8, '\xff');
    f.write(huge.data(), 8);
  }
  Reader reader(path);
  try {
    reader.ReadIndexed([](const Channel&, const Schema*, const MessageView&) {});
    FAIL() << "read a header longer than the file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bytes at offset"), std::string::npos) << e.what();
  }
  Reader again(path);
  ScanResult result;
  ScanAll(again, &result);
  EXPECT_FALSE(result.complete);
  EXPECT_FALSE(result.stop_reason.empty());
}

}  // namespace
}  // namespace direx::monitor::mcap
