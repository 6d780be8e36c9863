#include <catch2/catch.hpp>

#include <chrono>

#include "server/jobs/redis/RedisClient.h"
#include "tests/redis/RedisServerFixture.h"

using namespace lucent;
using namespace std::chrono_literals;

TEST_CASE("redis endpoint parsing", "[redis]") {
  const auto e = redis::Endpoint::parse("redis://db.local:6380");
  CHECK(e.host == "db.local");
  CHECK(e.port == 6380);
  CHECK(redis::Endpoint::parse("redis://h").port == 6379);
  CHECK_THROWS_AS(redis::Endpoint::parse("http://h:1"), std::invalid_argument);
  CHECK_THROWS_AS(redis::Endpoint::parse("redis://h:0"), std::invalid_argument);
  CHECK_THROWS_AS(redis::Endpoint::parse("redis://h:70000"), std::invalid_argument);
  CHECK_THROWS_AS(redis::Endpoint::parse("redis://h:12x"), std::invalid_argument);
  CHECK_THROWS_AS(redis::Endpoint::parse("redis://"), std::invalid_argument);
  CHECK_THROWS_AS(redis::Endpoint::parse("redis://user@h:1"), std::invalid_argument);
}

TEST_CASE("redis client: typed replies, binary values, pipeline, scripts", "[redis]") {
  test::RedisServer server;
  redis::RedisClient c(server.clientOptions());
  const std::string binary("a\0b\r\nc", 6);
  CHECK(c.command({"SET", "k", binary}).asString() == "OK");
  CHECK(c.command({"GET", "k"}).asString() == binary);
  CHECK(c.command({"GET", "missing"}).isNil());
  CHECK(c.command({"INCRBY", "n", "41"}).asInteger() == 41);
  CHECK_THROWS_AS(c.command({"INCR", "k"}), redis::RedisError);  // not an integer: an error reply
  CHECK(c.command({"PING"}).asString() == "PONG");                // ...and the connection is still fine

  const auto replies = c.pipeline({{"RPUSH", "l", "x", "y"}, {"LRANGE", "l", "0", "-1"}, {"INCR", "k"}, {"INCR", "n"}});
  REQUIRE(replies.size() == 4);
  CHECK(replies[0].asInteger() == 2);
  REQUIRE(replies[1].size() == 2);
  CHECK(replies[1][1].asString() == "y");
  CHECK(replies[2].type == redis::Reply::Type::Error);  // returned, not thrown
  CHECK(replies[3].asInteger() == 42);

  const std::string script = "return {KEYS[1], ARGV[1], tonumber(ARGV[2]) * 2}";
  const auto r = c.eval(script, {"key"}, {"arg", "21"});
  CHECK(r[0].asString() == "key");
  CHECK(r[1].asString() == "arg");
  CHECK(r[2].asInteger() == 42);
  c.command({"SCRIPT", "FLUSH"});  // as after a Redis restart: EVALSHA gets NOSCRIPT and reloads
  CHECK(c.eval(script, {"k2"}, {"a", "1"})[2].asInteger() == 2);

  const auto h = (c.command({"HSET", "h", "f1", "v1", "f2", "v2"}), c.command({"HGETALL", "h"}).asMap());
  CHECK(h.size() == 2);
  CHECK(h.at("f2") == "v2");
  CHECK_THROWS_AS(c.command({"GET", "k"}).asArray(), redis::RedisError);
}

TEST_CASE("redis client: fails fast while down, reconnects with backoff after a restart", "[redis]") {
  test::RedisServer server;
  redis::RedisClient c(server.clientOptions());
  c.command({"SET", "durable", "1"});
  server.kill9();
  CHECK_THROWS_AS(c.command({"GET", "durable"}), redis::RedisUnavailable);
  // While backing off, commands fail at once instead of waiting for connect timeouts.
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 20; ++i) CHECK_THROWS_AS(c.command({"PING"}), redis::RedisUnavailable);
  CHECK(std::chrono::steady_clock::now() - t0 < 2s);
  CHECK_FALSE(c.waitConnected(std::chrono::steady_clock::now() + 100ms));
  server.start();
  REQUIRE(c.waitConnected(std::chrono::steady_clock::now() + 5s));
  // AOF with fsync always: the write before the SIGKILL survived.
  CHECK(c.command({"GET", "durable"}).asString() == "1");
  CHECK(c.connects() >= 2);
}

TEST_CASE("redis pool: bounded leases", "[redis]") {
  test::RedisServer server;
  auto o = server.clientOptions();
  o.command_timeout = 200ms;
  redis::RedisPool pool(o, 2);
  {
    auto a = pool.lease();
    auto b = pool.lease();
    CHECK(a->command({"PING"}).asString() == "PONG");
    CHECK_THROWS_AS(pool.lease(), redis::RedisUnavailable);  // both busy: bounded, not unbounded growth
  }
  auto c = pool.lease();  // returned leases are reused
  CHECK(c->command({"PING"}).asString() == "PONG");
}

#include "server/jobs/redis/RedisWorkers.h"

TEST_CASE("redis queue URL: endpoint and tuning parameters", "[redis]") {
  const auto o = server::redisQueueOptions("redis://q.local:7000?visibility_ms=1500&max_deliveries=5&ranges=8&min_range_spp=2&prefix=x:",
                                           42);
  CHECK(o.client.endpoint.host == "q.local");
  CHECK(o.client.endpoint.port == 7000);
  CHECK(o.visibility_timeout == 1500ms);
  CHECK(o.max_deliveries == 5);
  CHECK(o.ranges_per_job == 8);
  CHECK(o.min_range_spp == 2);
  CHECK(server::redisQueueOptions("redis://h:1", 1).min_range_spp == 16);
  CHECK(o.prefix == "x:");
  CHECK(o.max_queued == 42);
  CHECK(server::redisQueueOptions("redis://h:1", 1).visibility_timeout == 30000ms);  // defaults
  CHECK_THROWS_AS(server::redisQueueOptions("redis://h:1?visibility_ms=0", 1), std::invalid_argument);
  CHECK_THROWS_AS(server::redisQueueOptions("redis://h:1?ranges=abc", 1), std::invalid_argument);
  CHECK_THROWS_AS(server::redisQueueOptions("redis://h:1?min_range_spp=0", 1), std::invalid_argument);
  CHECK_THROWS_AS(server::redisQueueOptions("redis://h:1?colour=red", 1), std::invalid_argument);
  CHECK_THROWS_AS(server::redisQueueOptions("redis://h:1?ranges", 1), std::invalid_argument);
}
