// The pieces of batch jobs that need no process: the hash is the same however
// its bytes arrive; shards cut a selection into contiguous parts that cover it
// once; a shard's stamp reads back as written; a fingerprint names what
// changed.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/batch/fingerprint.h"
#include "host/batch/shards.h"
#include "host/core/hash.h"
#include "tests/support/test_support.h"

namespace ks = keysmith;

TEST(Hash, SameValueHoweverTheBytesArrive) {
  std::vector<unsigned char> bytes(1000);
  std::mt19937 rng(3);
  for (auto& b : bytes) b = static_cast<unsigned char>(rng());
  const std::uint64_t whole = ks::hash_bytes(bytes.data(), bytes.size());
  for (size_t step : {1, 7, 31, 32, 33, 500}) {
    ks::Hasher h;
    for (size_t at = 0; at < bytes.size(); at += step) h.update(bytes.data() + at, std::min(step, bytes.size() - at));
    EXPECT_EQ(h.digest(), whole) << step;
  }
  // Any one byte changed, or one more byte, changes it.
  for (size_t at : {0, 31, 32, 999}) {
    std::vector<unsigned char> other = bytes;
    other[at] ^= 1;
    EXPECT_NE(ks::hash_bytes(other.data(), other.size()), whole) << at;
  }
  bytes.push_back(0);
  EXPECT_NE(ks::hash_bytes(bytes.data(), bytes.size()), whole);
  EXPECT_EQ(ks::hex64(0x0123456789abcdefull), "0123456789abcdef");
}

TEST(Shards, ContiguousPartsCoverTheSelectionOnce) {
  for (size_t total : {0, 1, 2, 7, 100, 1001})
    for (int count : {1, 2, 3, 7, 16}) {
      size_t next = 0;
      for (int i = 1; i <= count; ++i) {
        const ks::ShapeRange r = ks::shard_range({i, count}, total);
        EXPECT_EQ(r.begin, next) << total << " " << i << "/" << count;
        EXPECT_LE(r.end - r.begin, total / count + 1);
        next = r.end;
      }
      EXPECT_EQ(next, total);
    }
  EXPECT_EQ(ks::parse_shard("2/4").index, 2);
  EXPECT_EQ(ks::parse_shard("2/4").count, 4);
  for (const char* bad : {"0/3", "4/3", "3", "a/b", "1/", "/2", "-1/2", "1/3x"})
    EXPECT_THROW(ks::parse_shard(bad), std::invalid_argument) << bad;
}

TEST(Shards, StampReadsBackAsWritten) {
  const ks::ShardStamp stamp{"0123456789abcdef", {3, 8}, 1005, 123456};
  const auto back = ks::read_shard_stamp(ks::shard_extras(stamp));
  ASSERT_TRUE(back);
  EXPECT_EQ(back->run, stamp.run);
  EXPECT_EQ(back->shard.index, 3);
  EXPECT_EQ(back->shard.count, 8);
  EXPECT_EQ(back->total, 1005u);
  EXPECT_EQ(back->reserve_json, 123456u);
  EXPECT_FALSE(ks::read_shard_stamp(""));
  EXPECT_FALSE(ks::read_shard_stamp("{\"units\":\"m\"}"));
}

TEST(Fingerprint, NamesWhatChanged) {
  ks::testing::TempDir dir;
  { std::ofstream(dir.file("a.txt")) << "one"; }
  ks::Fingerprint before;
  before.add_value("command", "retarget");
  before.add_file("source", dir.file("a.txt"));
  before.add_value("--examples", "jawOpen");
  const ks::Fingerprint back = ks::Fingerprint::from_json(before.to_json());
  EXPECT_EQ(back.id(), before.id());
  EXPECT_EQ(before.difference(back), "");

  ks::Fingerprint option;
  option.add_value("command", "retarget");
  option.add_file("source", dir.file("a.txt"));
  option.add_value("--examples", "jawOpen,eyeBlink_L");
  EXPECT_NE(option.id(), before.id());
  EXPECT_EQ(option.difference(before), "--examples changed (jawOpen before, jawOpen,eyeBlink_L now)");

  { std::ofstream(dir.file("a.txt")) << "two"; }
  ks::Fingerprint file;
  file.add_value("command", "retarget");
  file.add_file("source", dir.file("a.txt"));
  file.add_value("--examples", "jawOpen");
  EXPECT_EQ(file.difference(before), "the source changed");
  EXPECT_EQ(file.difference(ks::Fingerprint::from_json("not json")), "the saved state is unreadable");
}
