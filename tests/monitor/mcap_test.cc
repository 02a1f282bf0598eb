#include <gtest/gtest.h>
#include <malloc.h>
#include <sched.h>
#include <sys/mount.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "monitor/mcap_reader.h"
#include "monitor/mcap_writer.h"

namespace direx::monitor::mcap {
namespace {

namespace fs = std::filesystem;

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kGlibcHeap = false;  // the sanitizer's allocator owns malloc: mallinfo2 says nothing
#else
constexpr bool kGlibcHeap = true;
#endif

// Bytes the process holds from malloc, small blocks and mmapped ones alike.
std::size_t HeapInUse() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

// This process's open descriptors on files under `dir` (a deleted file's
// link reads "<path> (deleted)").
std::vector<std::string> OpenFilesUnder(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& fd : fs::directory_iterator("/proc/self/fd")) {
    std::error_code ec;
    const std::string target = fs::read_symlink(fd.path(), ec).string();
    if (!ec && target.rfind(dir.string() + "/", 0) == 0) out.push_back(target);
  }
  return out;
}

std::vector<std::string> FilesIn(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& f : fs::directory_iterator(dir)) out.push_back(f.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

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

// Chunks of three messages on three channels, one per Flush() as the recorder
// makes them; `first` numbers the messages.
void WriteChunks(Writer& writer, const std::vector<std::uint16_t>& channels, int first, int n) {
  for (int i = first; i < first + n; ++i) {
    for (const std::uint16_t c : channels) {
      const auto t = static_cast<std::uint64_t>(i) * 10 + c;
      writer.Write(c, static_cast<std::uint32_t>(i), t, t, "payload-" + std::to_string(i));
    }
    writer.Flush();
  }
}

std::vector<std::uint16_t> ThreeChannels(Writer& writer) {
  const auto s = writer.AddSchema("direx.A", "protobuf", "schema-bytes");
  return {writer.AddChannel(s, "sensors", "protobuf"), writer.AddChannel(s, "motors", "protobuf"),
          writer.AddChannel(s, "poses", "protobuf")};
}

// Issue 15 (the soak): the writer kept every chunk's ChunkIndex, with a
// std::map of its message index offsets, for the summary: about 700 bytes of
// heap a chunk, 5 MiB an hour of the soak's 8,000 chunks. Its heap must not
// grow with the number of chunks.
TEST_F(McapTest, HeapDoesNotGrowWithTheChunkCount) {
  if (!kGlibcHeap) GTEST_SKIP() << "a sanitizer's allocator owns malloc in this build";
  const std::string path = Path("long.mcap");
  Writer writer(path);
  const auto channels = ThreeChannels(writer);
  // Past the first spill, every buffer has its steady capacity.
  WriteChunks(writer, channels, 0, 2000);
  const std::size_t before = HeapInUse();
  WriteChunks(writer, channels, 2000, 20000);
  const std::size_t after = HeapInUse();
  EXPECT_LT(static_cast<double>(after) - static_cast<double>(before), 4096.0)
      << "the heap grew from " << before << " to " << after << " bytes over 20,000 chunks";
  EXPECT_EQ(writer.chunk_count(), 22000u);
  EXPECT_LE(writer.index_bytes_in_memory(), WriterOptions{}.index_memory + 256);
  EXPECT_GT(writer.index_bytes_spilled(), 0u);
  writer.Close();

  // Every chunk is in the summary, and the index reads every message.
  Reader reader(path);
  const auto summary = reader.ReadSummary();
  ASSERT_TRUE(summary.has_value());
  ASSERT_EQ(summary->chunk_indexes.size(), 22000u);
  EXPECT_EQ(summary->chunk_indexes.back().message_index_offsets.size(), 3u);
  int at = 0;
  bool in_order = true;
  const auto n = reader.ReadIndexed([&](const Channel&, const Schema*, const MessageView& m) {
    in_order &= m.data == "payload-" + std::to_string(at++ / 3);
  });
  EXPECT_EQ(n, 66000u);
  EXPECT_TRUE(in_order);
}

// The chunk indexes of the side file make the same bytes as those held in
// memory; the side file is open but unlinked while the writer runs (nothing
// in the folder) and closed by Close().
TEST_F(McapTest, ChunkIndexesFromTheSideFileMakeTheSameFile) {
  WriterOptions spill_all;
  spill_all.index_memory = 0;
  WriterOptions in_memory;
  in_memory.index_memory = std::numeric_limits<std::size_t>::max();
  Writer spilled(Path("spilled.mcap"), spill_all);
  Writer held(Path("held.mcap"), in_memory);
  const auto a = ThreeChannels(spilled);
  const auto b = ThreeChannels(held);
  EXPECT_TRUE(OpenFilesUnder(dir_).size() == 2u) << "the two recordings only";
  for (int round = 0; round < 5; ++round) {
    WriteChunks(spilled, a, 100 * round, 100);
    WriteChunks(held, b, 100 * round, 100);
    // Different chunks on different channels too.
    spilled.Write(a[round % 3], 0, 100000 + round, 0, "odd");
    held.Write(b[round % 3], 0, 100000 + round, 0, "odd");
  }
  EXPECT_EQ(spilled.index_bytes_in_memory(), 0u);
  EXPECT_GT(spilled.index_bytes_spilled(), 0u);
  EXPECT_EQ(held.index_bytes_spilled(), 0u);
  EXPECT_EQ(FilesIn(dir_), (std::vector<std::string>{"held.mcap", "spilled.mcap"}));
  int side_files = 0;
  for (const std::string& open : OpenFilesUnder(dir_)) {
    if (open.find(".spilled.mcap.index-") != std::string::npos) {
      EXPECT_NE(open.find("(deleted)"), std::string::npos) << open;
      ++side_files;
    }
  }
  EXPECT_EQ(side_files, 1);
  spilled.Close();
  held.Close();
  EXPECT_TRUE(OpenFilesUnder(dir_).empty());
  EXPECT_EQ(FilesIn(dir_), (std::vector<std::string>{"held.mcap", "spilled.mcap"}));
  const std::string bytes = ReadFile(Path("spilled.mcap"));
  EXPECT_TRUE(bytes == ReadFile(Path("held.mcap"))) << "the files differ";
  Reader reader(Path("spilled.mcap"));
  const auto summary = reader.ReadSummary();
  ASSERT_TRUE(summary.has_value());
  EXPECT_EQ(summary->chunk_indexes.size(), 501u);
  EXPECT_EQ(reader.ReadIndexed([](const Channel&, const Schema*, const MessageView&) {}), 1505u);
}

// A disk that fills while chunk indexes go to the side file: the writer
// throws, Abandon() ends the file at its last complete chunk (the side
// file's space is given back first) and nothing else is left.
TEST_F(McapTest, AFullDiskWhileSpillingLeavesAReadableFileAndNoSideFile) {
  if (::unshare(CLONE_NEWNS) != 0)
    GTEST_SKIP() << "needs a mount namespace: " << std::strerror(errno);
  ASSERT_EQ(::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr), 0)
      << std::strerror(errno);
  const fs::path disk = dir_ / "disk";
  fs::create_directories(disk);
  ASSERT_EQ(::mount("tmpfs", disk.c_str(), "tmpfs", 0, "size=256k"), 0) << std::strerror(errno);
  const std::string path = (disk / "recording.mcap").string();
  WriterOptions options;
  options.index_memory = 0;
  std::string error;
  int written = 0;
  {
    Writer writer(path, options);
    const auto channels = ThreeChannels(writer);
    try {
      for (; written < 100000; ++written) WriteChunks(writer, channels, written, 1);
    } catch (const std::runtime_error& e) {
      error = e.what();
    }
    EXPECT_GT(writer.index_bytes_spilled(), 0u);
    EXPECT_TRUE(writer.Abandon());
  }
  EXPECT_NE(error.find("No space left on device"), std::string::npos) << error;
  EXPECT_TRUE(OpenFilesUnder(disk).empty());
  EXPECT_EQ(FilesIn(disk), std::vector<std::string>{"recording.mcap"});
  Reader reader(path);
  ScanResult result;
  const auto got = ScanAll(reader, &result);
  EXPECT_TRUE(result.complete) << result.stop_reason;
  EXPECT_GT(got.size(), 300u);
  EXPECT_LE(got.size(), 3u * static_cast<unsigned>(written + 1));
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].data, "payload-" + std::to_string(i / 3)) << i;
  }
  ::umount2(disk.c_str(), MNT_DETACH);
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
