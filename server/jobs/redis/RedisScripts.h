#pragma once
// The farm's Lua scripts (RedisScripts.cpp has their text and ARGV). Each shares one prelude of
// helpers; ARGV[1] is always the key prefix and ARGV[2] the event stream cap.
#include <string>

namespace lucent::server::redis_scripts {

// The prelude followed by `body`: a script that can call the shared helpers.
std::string script(const char* body);

extern const std::string kSubmit;
extern const std::string kStart;
extern const std::string kHeartbeat;
extern const std::string kCommit;
extern const std::string kCommitTile;
extern const std::string kRestoreTile;
extern const std::string kDrop;
extern const std::string kRelease;
extern const std::string kPoison;
extern const std::string kReissue;
extern const std::string kCancel;
extern const std::string kFail;
extern const std::string kCleanup;
extern const std::string kIssue;

}  // namespace lucent::server::redis_scripts
