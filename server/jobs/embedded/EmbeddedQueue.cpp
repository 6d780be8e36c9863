// The embedded queue: one SQLite table (WAL, synchronous=FULL) holds every job record; an in-process
// condition variable wakes workers and an in-process hub fans events out to SSE subscribers.
// One connection guarded by a mutex is enough for one process (SQLite serializes writers anyway);
// BEGIN IMMEDIATE keeps claims correct even if a second process opened the same file.
//
// A full or failing disk (issue 27): a commit that fails with SQLITE_FULL / SQLITE_IOERR throws
// StorageFailure and is reported to StorageHealth. The worker-side writes that must not be lost
// (finish, retryLater, release) are then kept in `pending_` and retried by the maintenance thread until
// they land; reads show the pending state. The same thread re-checks the running records: one that no
// worker of this process holds (nothing should leave one, but a stranded job is the worst outcome) goes
// back to the queue, so no restart is needed.
#include <sqlite3.h>

#include <atomic>
#include <condition_variable>
#include <list>
#include <mutex>
#include <random>
#include <set>
#include <thread>
#include <unordered_map>

#include "server/jobs/JobQueue.h"
#include "server/jobs/StorageHealth.h"

namespace lucent::server {
namespace {

constexpr int kSchemaVersion = 2;

// A failed SQLite call as the queue's exception: the disk (full, I/O error) is a StorageFailure, the
// rest QueueUnavailable.
[[noreturn]] void throwSqlite(sqlite3* db, int rc, const std::string& what) {
  const std::string msg = what + ": " + sqlite3_errmsg(db);
  const int primary = rc & 0xff;
  if (primary == SQLITE_FULL) throw StorageFailure(StorageArea::Database, "disk_full", msg);
  if (primary == SQLITE_IOERR) throw StorageFailure(StorageArea::Database, "io_error", msg);
  throw QueueUnavailable(msg);
}

class Statement {
public:
  Statement(sqlite3* db, const char* sql) {
    if (const int rc = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr); rc != SQLITE_OK)
      throwSqlite(db, rc, "sqlite prepare");
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  Statement& bind(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Statement& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  Statement& bind(int i, double v) {
    sqlite3_bind_double(stmt_, i, v);
    return *this;
  }
  // True while a row is available.
  bool step() {
    int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throwSqlite(sqlite3_db_handle(stmt_), rc, "sqlite step");
  }
  std::string text(int col) const {
    auto* p = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, col));
    return p ? std::string(p, sqlite3_column_bytes(stmt_, col)) : std::string();
  }
  std::int64_t integer(int col) const { return sqlite3_column_int64(stmt_, col); }
  double real(int col) const { return sqlite3_column_double(stmt_, col); }

private:
  sqlite3_stmt* stmt_ = nullptr;
};

constexpr const char* kColumns =
    "id, state, priority, scene, mode, report, convergence, error, created, started, finished, attempts, "
    "cancel_requested, error_code, retries";

JobRecord readRecord(const Statement& s) {
  JobRecord r;
  r.id = s.text(0);
  r.state = parseState(s.text(1)).value_or(JobState::Failed);
  r.priority = static_cast<int>(s.integer(2));
  r.scene = s.text(3);
  r.mode = s.text(4);
  r.report = s.text(5);
  r.convergence = s.text(6);
  r.error = s.text(7);
  r.created = s.real(8);
  r.started = s.real(9);
  r.finished = s.real(10);
  r.attempts = static_cast<int>(s.integer(11));
  r.cancel_requested = s.integer(12) != 0;
  r.error_code = s.text(13);
  r.retries = static_cast<int>(s.integer(14));
  return r;
}

std::string newId() {
  // random_device per call is fine here: ids are made once per accepted request.
  std::random_device rd;
  std::uint64_t v = (std::uint64_t(rd()) << 32) ^ rd();
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

class EmbeddedQueue final : public JobQueue {
public:
  explicit EmbeddedQueue(const EmbeddedQueueOptions& o) : options_(o) {
    if (sqlite3_open_v2(o.database.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                        nullptr) != SQLITE_OK) {
      std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw QueueUnavailable("cannot open " + o.database + ": " + msg);
    }
    sqlite3_busy_timeout(db_, 5000);
    exec("PRAGMA journal_mode=WAL");
    exec("PRAGMA synchronous=FULL");  // a 202 means the row survives a power cut, not only kill -9
    int version = 0;
    {
      Statement s(db_, "PRAGMA user_version");
      if (s.step()) version = static_cast<int>(s.integer(0));
    }
    if (version > kSchemaVersion) {
      sqlite3_close(db_);
      throw QueueUnavailable(o.database + " has schema version " + std::to_string(version) +
                             ", newer than this lucentd (" + std::to_string(kSchemaVersion) + ")");
    }
    if (version < 1) {
      exec("BEGIN IMMEDIATE");
      exec("CREATE TABLE IF NOT EXISTS jobs (seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT UNIQUE NOT NULL, "
           "state TEXT NOT NULL, priority INTEGER NOT NULL DEFAULT 0, scene TEXT NOT NULL, mode TEXT NOT NULL "
           "DEFAULT '', report TEXT NOT NULL DEFAULT '', convergence TEXT NOT NULL DEFAULT '[]', error TEXT NOT "
           "NULL DEFAULT '', created REAL NOT NULL, started REAL NOT NULL DEFAULT 0, finished REAL NOT NULL "
           "DEFAULT 0, attempts INTEGER NOT NULL DEFAULT 0, cancel_requested INTEGER NOT NULL DEFAULT 0)");
      exec("CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs(state, priority DESC, seq)");
      exec("PRAGMA user_version=1");
      exec("COMMIT");
      version = 1;
    }
    if (version < 2) {
      // Version 2 (issue 27): coded errors, storage retries, and a row the storage probe rewrites.
      exec("BEGIN IMMEDIATE");
      exec("ALTER TABLE jobs ADD COLUMN error_code TEXT NOT NULL DEFAULT ''");
      exec("ALTER TABLE jobs ADD COLUMN retries INTEGER NOT NULL DEFAULT 0");
      exec("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)");
      exec("PRAGMA user_version=2");
      exec("COMMIT");
    }
    recover();
    maintenance_ = std::thread([this] { maintain(); });
  }

  ~EmbeddedQueue() override {
    shutdown();
    {
      std::lock_guard w(wakeMutex_);
      closing_ = true;
    }
    wake_.notify_all();
    if (maintenance_.joinable()) maintenance_.join();
    // A last try for writes still in memory (the process is stopping; recover() handles the rest).
    try {
      std::lock_guard lock(dbMutex_);
      flushPendingLocked();
    } catch (const std::exception&) {
    }
    sqlite3_close(db_);
  }

  JobRecord submit(const std::string& scene, int priority, const std::string& mode,
                   const std::string& initial_report) override {
    std::lock_guard lock(dbMutex_);
    JobRecord r;
    reported([&] {
      Transaction tx(*this);
      std::size_t queued = countQueuedLocked();
      if (queued >= options_.max_queued) throw QueueFull(options_.max_queued);
      r.id = newId();
      r.priority = priority;
      r.scene = scene;
      r.mode = mode;
      r.report = initial_report;
      r.convergence = "[]";
      r.created = unixNow();
      Statement s(db_, "INSERT INTO jobs (id, state, priority, scene, mode, report, created) VALUES (?,?,?,?,?,?,?)");
      s.bind(1, r.id).bind(2, std::string(stateName(JobState::Queued))).bind(3, std::int64_t(priority));
      s.bind(4, scene).bind(5, mode).bind(6, initial_report).bind(7, r.created);
      s.step();
      tx.commit();  // durable from here (synchronous=FULL): only now may the caller answer 202
    });
    {
      std::lock_guard w(wakeMutex_);
      ++queuedHint_;
    }
    wake_.notify_one();
    return r;
  }

  std::optional<JobRecord> get(const std::string& id) override {
    std::optional<JobRecord> rec;
    {
      std::lock_guard lock(dbMutex_);
      Statement s(db_, (std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?").c_str());
      s.bind(1, id);
      if (s.step()) rec = readRecord(s);
      if (rec) overlayPendingLocked(*rec);
    }
    if (rec && rec->state == JobState::Running) overlayLive(*rec);
    return rec;
  }

  std::vector<JobRecord> list(std::size_t limit, const std::string& before = {}) override {
    std::vector<JobRecord> out;
    {
      std::lock_guard lock(dbMutex_);
      std::int64_t below = INT64_MAX;  // seq is the submission order
      if (!before.empty()) {
        Statement c(db_, "SELECT seq FROM jobs WHERE id = ?");
        c.bind(1, before);
        if (!c.step()) throw UnknownCursor();
        below = c.integer(0);
      }
      Statement s(db_,
                  "SELECT id, state, priority, '', mode, report, '', error, created, started, finished, attempts, "
                  "cancel_requested, error_code, retries FROM jobs WHERE seq < ? ORDER BY seq DESC LIMIT ?");
      s.bind(1, below).bind(2, static_cast<std::int64_t>(limit));
      while (s.step()) out.push_back(readRecord(s));
      for (auto& r : out) overlayPendingLocked(r);
    }
    for (auto& r : out)
      if (r.state == JobState::Running) overlayLive(r);
    return out;
  }

  std::optional<JobRecord> cancel(const std::string& id) override {
    bool notifyWorker = false, cancelledHeld = false;
    std::optional<JobRecord> rec;
    {
      std::lock_guard lock(dbMutex_);
      {
        Statement s(db_, (std::string("SELECT ") + kColumns + " FROM jobs WHERE id = ?").c_str());
        s.bind(1, id);
        if (!s.step()) return std::nullopt;
        rec = readRecord(s);
      }
      if (auto p = pending_.find(id); p != pending_.end()) {
        // Its last write is still in memory: a finished job stays as it is; one given back to the queue
        // (a storage failure) is cancelled there, in memory first like the write it replaces.
        overlayPendingLocked(*rec);
        if (p->second.state == JobState::Queued) {
          Pending cancelled;
          cancelled.state = JobState::Cancelled;
          cancelled.error = "cancelled before it started";
          cancelled.finished = unixNow();
          p->second = std::move(cancelled);
          overlayPendingLocked(*rec);
          cancelledHeld = true;
        }
      } else {
        reported([&] {
          Transaction tx(*this);
          if (rec->state == JobState::Queued) {
            Statement u(db_, "UPDATE jobs SET state = 'cancelled', finished = ?, error = ? WHERE id = ?");
            rec->state = JobState::Cancelled;
            rec->finished = unixNow();
            rec->error = "cancelled before it started";
            u.bind(1, rec->finished).bind(2, rec->error).bind(3, id);
            u.step();
          } else if (rec->state == JobState::Running && !rec->cancel_requested) {
            Statement u(db_, "UPDATE jobs SET cancel_requested = 1 WHERE id = ?");
            u.bind(1, id);
            u.step();
            rec->cancel_requested = true;
            notifyWorker = true;
          }
          tx.commit();
        });
      }
    }
    if (rec->state == JobState::Cancelled && (rec->started == 0 || cancelledHeld))
      broadcast({id, "cancelled", R"({"state":"cancelled","spp":0})"});
    if (notifyWorker) {
      std::function<void(const std::string&)> handler;
      {
        std::lock_guard h(handlerMutex_);
        handler = cancelHandler_;
      }
      if (handler) handler(id);
    }
    if (rec->state == JobState::Running) overlayLive(*rec);
    return rec;
  }

  std::size_t queuedCount() override {
    std::lock_guard lock(dbMutex_);
    std::size_t n = countQueuedLocked();
    for (const auto& [id, p] : pending_) n += p.state == JobState::Queued;
    return n;
  }

  std::map<JobState, std::size_t> countByState() override {
    std::map<JobState, std::size_t> out;
    for (JobState s : {JobState::Queued, JobState::Running, JobState::Done, JobState::Failed, JobState::Cancelled})
      out[s] = 0;
    std::lock_guard lock(dbMutex_);
    Statement s(db_, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
    while (s.step())
      if (auto st = parseState(s.text(0))) out[*st] = static_cast<std::size_t>(s.integer(1));
    // Pending writes: the table still says running.
    for (const auto& [id, p] : pending_) {
      if (out[JobState::Running] > 0) --out[JobState::Running];
      ++out[p.state];
    }
    return out;
  }

  std::optional<JobRecord> claim(const std::string& /*worker*/, std::chrono::milliseconds timeout) override {
    auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      {
        // Reset before looking, so a submit that commits after the look still wakes the wait below.
        std::lock_guard w(wakeMutex_);
        if (stopping_) return std::nullopt;
        queuedHint_ = 0;
      }
      if (auto r = tryClaim()) return r;
      std::unique_lock w(wakeMutex_);
      if (wake_.wait_until(w, deadline, [&] { return stopping_ || queuedHint_ > 0; }) == false) return std::nullopt;
    }
  }

  void onCancelRequested(std::function<void(const std::string& id)> handler) override {
    std::lock_guard h(handlerMutex_);
    cancelHandler_ = std::move(handler);
  }

  void publishProgress(const std::string& id, const std::string& report, const std::string& convergence,
                       std::shared_ptr<const Image> image, std::uint64_t image_spp) override {
    bool persist = false;
    const bool hasImage = image != nullptr;
    {
      std::lock_guard lock(liveMutex_);
      Live& l = live_[id];
      l.report = report;
      l.convergence = convergence;
      if (image) {
        l.image = {image_spp, std::move(image)};
      }
      auto now = std::chrono::steady_clock::now();
      if (now - l.persisted >= options_.persist_interval) {
        l.persisted = now;
        persist = true;
      }
    }
    if (persist) {
      // Running progress survives a restart only approximately (the film checkpoint is authoritative);
      // writing it rarely keeps fsyncs off the render path. Best effort: a full disk does not stop the
      // render (the in-memory copy is what readers see).
      try {
        std::lock_guard lock(dbMutex_);
        reported([&] {
          Transaction tx(*this);
          Statement s(db_, "UPDATE jobs SET report = ?, convergence = ? WHERE id = ? AND state = 'running'");
          s.bind(1, report).bind(2, convergence).bind(3, id);
          s.step();
          tx.commit();
        });
      } catch (const StorageFailure&) {
      } catch (const QueueUnavailable&) {
      }
    }
    broadcast({id, "progress", report});
    if (hasImage)
      broadcast({id, "image", "{\"spp\":" + std::to_string(image_spp) + ",\"url\":\"/v1/jobs/" + id +
                                  "/image?format=png&spp=" + std::to_string(image_spp) + "\"}"});
  }

  void publishDenoised(const std::string& id, std::shared_ptr<const Image> image, std::uint64_t spp) override {
    if (!image) return;
    {
      std::lock_guard lock(liveMutex_);
      live_[id].denoised = {spp, std::move(image)};
    }
    broadcast({id, "image", "{\"spp\":" + std::to_string(spp) + ",\"url\":\"/v1/jobs/" + id +
                                "/image?format=png&variant=denoised&spp=" + std::to_string(spp) +
                                "\",\"variant\":\"denoised\"}"});
  }

  void release(const std::string& id) override {
    {
      std::lock_guard lock(dbMutex_);
      Pending p;
      p.state = JobState::Queued;
      p.release = true;
      settleLocked(id, std::move(p));
    }
    std::lock_guard lock(liveMutex_);
    live_.erase(id);
  }

  void retryLater(const std::string& id, const std::string& code, const std::string& error) override {
    {
      std::lock_guard lock(dbMutex_);
      Pending p;
      p.state = JobState::Queued;
      p.error = error;
      p.error_code = code;
      settleLocked(id, std::move(p));
    }
    {
      std::lock_guard lock(liveMutex_);
      live_.erase(id);
    }
    broadcast({id, "progress",
               "{\"state\":\"queued\",\"error_code\":" + quote(code) + ",\"error\":" + quote(error) + "}"});
    {
      std::lock_guard w(wakeMutex_);
      ++queuedHint_;
    }
    wake_.notify_one();
  }

  void finish(const std::string& id, JobState state, const std::string& error, const std::string& report,
              const std::string& convergence, const std::string& error_code = std::string()) override {
    {
      std::lock_guard lock(dbMutex_);
      Pending p;
      p.state = state;
      p.error = error;
      p.error_code = error_code;
      p.report = report;
      p.convergence = convergence;
      p.finished = unixNow();
      settleLocked(id, std::move(p));
    }
    // The final images are on disk now; the in-memory copy is no longer needed.
    {
      std::lock_guard lock(liveMutex_);
      live_.erase(id);
    }
    std::string data = report.empty() ? std::string("{}") : report;
    // {"state", "error"?} prefixed into the report object so a client needs no second request.
    std::string prefix = "{\"state\":\"" + std::string(stateName(state)) + "\"";
    if (!error.empty()) prefix += ",\"error\":" + quote(error);
    if (!error_code.empty()) prefix += ",\"error_code\":" + quote(error_code);
    data = data.size() > 2 ? prefix + "," + data.substr(1) : prefix + "}";
    broadcast({id, std::string(stateName(state)), data});
  }

  std::optional<LiveImage> latestImage(const std::string& id) override {
    std::lock_guard lock(liveMutex_);
    auto it = live_.find(id);
    if (it == live_.end() || !it->second.image.image) return std::nullopt;
    return it->second.image;
  }

  std::optional<LiveImage> latestDenoisedImage(const std::string& id) override {
    std::lock_guard lock(liveMutex_);
    auto it = live_.find(id);
    if (it == live_.end() || !it->second.denoised.image) return std::nullopt;
    return it->second.denoised;
  }

  std::unique_ptr<Subscription> subscribe(const std::string& id,
                                          std::function<void(const JobEvent&)> callback) override {
    auto sub = std::make_shared<Sub>();
    sub->id = id;
    sub->callback = std::move(callback);
    {
      std::lock_guard lock(subMutex_);
      subs_.push_back(sub);
    }
    return std::make_unique<SubHandle>(*this, sub);
  }

  void shutdown() override {
    {
      std::lock_guard w(wakeMutex_);
      stopping_ = true;
    }
    wake_.notify_all();
  }

private:
  struct Live {
    std::string report, convergence;
    LiveImage image;
    LiveImage denoised;  // jobs that denoise: the latest denoised preview
    std::chrono::steady_clock::time_point persisted = std::chrono::steady_clock::now();
  };
  struct Sub {
    std::string id;
    std::function<void(const JobEvent&)> callback;
    // Recursive: the callback may drop the last reference to its own subscriber, whose destructor then
    // unsubscribes on this same thread while the callback runs.
    std::recursive_mutex mutex;
    bool alive = true;
  };
  struct SubHandle final : Subscription {
    SubHandle(EmbeddedQueue& q, std::shared_ptr<Sub> s) : queue(q), sub(std::move(s)) {}
    ~SubHandle() override {
      {
        std::lock_guard lock(queue.subMutex_);
        queue.subs_.remove(sub);
      }
      // Waits for a callback in flight on another thread, so none runs after this returns.
      std::lock_guard lock(sub->mutex);
      sub->alive = false;
    }
    EmbeddedQueue& queue;
    std::shared_ptr<Sub> sub;
  };
  // RAII BEGIN IMMEDIATE / ROLLBACK unless committed. Caller holds dbMutex_.
  class Transaction {
  public:
    explicit Transaction(EmbeddedQueue& q) : q_(q) { q_.exec("BEGIN IMMEDIATE"); }
    ~Transaction() {
      if (!done_) sqlite3_exec(q_.db_, "ROLLBACK", nullptr, nullptr, nullptr);
    }
    void commit() {
      q_.exec("COMMIT");
      done_ = true;
    }

  private:
    EmbeddedQueue& q_;
    bool done_ = false;
  };

  static std::string quote(const std::string& s) {
    std::string out = "\"";
    for (unsigned char c : s) {
      if (c == '"' || c == '\\') {
        out += '\\';
        out += static_cast<char>(c);
      } else if (c < 0x20) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", c);
        out += buf;
      } else {
        out += static_cast<char>(c);
      }
    }
    return out + "\"";
  }

  void exec(const char* sql) {
    char* err = nullptr;
    const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &err);
    if (rc != SQLITE_OK) {
      sqlite3_free(err);
      throwSqlite(db_, rc, std::string("sqlite: ") + sql);
    }
  }

  // Runs a write and tells StorageHealth how the disk took it. Caller holds dbMutex_.
  template <class F>
  void reported(F&& write) {
    try {
      write();
    } catch (const StorageFailure& e) {
      if (options_.storage) options_.storage->failed(StorageArea::Database, e.code(), e.what());
      throw;
    }
    if (options_.storage) options_.storage->succeeded(StorageArea::Database);
  }

  std::size_t countQueuedLocked() {
    Statement s(db_, "SELECT COUNT(*) FROM jobs WHERE state = 'queued'");
    s.step();
    return static_cast<std::size_t>(s.integer(0));
  }

  // A write of a worker that must land: the state a claimed job moves to. Kept in pending_ while the
  // disk refuses it.
  struct Pending {
    JobState state = JobState::Queued;
    std::string error, error_code, report, convergence;  // finish and retryLater
    double finished = 0;                                 // finish
    bool release = false;  // queued by a graceful release (no error, no retry counted)
  };

  void writePendingLocked(const std::string& id, const Pending& p) {
    reported([&] {
      Transaction tx(*this);
      if (p.state == JobState::Queued && p.release) {
        Statement s(db_,
                    "UPDATE jobs SET state = 'queued', attempts = MAX(attempts - 1, 0) WHERE id = ? AND state = "
                    "'running' AND cancel_requested = 0");
        s.bind(1, id);
        s.step();
      } else if (p.state == JobState::Queued) {
        Statement s(db_,
                    "UPDATE jobs SET state = 'queued', attempts = MAX(attempts - 1, 0), retries = retries + 1, "
                    "error = ?, error_code = ? WHERE id = ? AND state = 'running'");
        s.bind(1, p.error).bind(2, p.error_code).bind(3, id);
        s.step();
      } else {
        Statement s(db_,
                    "UPDATE jobs SET state = ?, error = ?, error_code = ?, report = CASE WHEN ? = '' THEN report ELSE "
                    "? END, convergence = CASE WHEN ? = '' THEN convergence ELSE ? END, finished = ? WHERE id = ? "
                    "AND state = 'running'");
        s.bind(1, std::string(stateName(p.state))).bind(2, p.error).bind(3, p.error_code);
        s.bind(4, p.report).bind(5, p.report).bind(6, p.convergence).bind(7, p.convergence);
        s.bind(8, p.finished).bind(9, id);
        s.step();
      }
      tx.commit();
    });
  }

  // The worker is done with `id`: writes where it goes, or keeps the write for the maintenance thread.
  void settleLocked(const std::string& id, Pending p) {
    owned_.erase(id);
    pending_.erase(id);
    try {
      writePendingLocked(id, p);
    } catch (const StorageFailure&) {
      pending_.emplace(id, std::move(p));
    } catch (const QueueUnavailable&) {
      pending_.emplace(id, std::move(p));
    }
  }

  // Writes what pending_ holds, oldest claim first, until the disk refuses one. Returns true if a job
  // went back to the queue (claimers are woken).
  bool flushPendingLocked() {
    bool queued = false;
    while (!pending_.empty()) {
      auto it = pending_.begin();
      writePendingLocked(it->first, it->second);  // throws: the rest waits for the next round
      queued = queued || it->second.state == JobState::Queued;
      pending_.erase(it);
    }
    if (queued) {
      std::lock_guard w(wakeMutex_);
      ++queuedHint_;
    }
    if (queued) wake_.notify_all();
    return queued;
  }

  void overlayPendingLocked(JobRecord& r) const {
    auto it = pending_.find(r.id);
    if (it == pending_.end()) return;
    const Pending& p = it->second;
    if (p.release) {
      if (!r.cancel_requested) r.state = JobState::Queued;
      return;
    }
    r.state = p.state;
    r.error = p.error;
    r.error_code = p.error_code;
    if (p.state == JobState::Queued) {
      r.retries += 1;
      return;
    }
    if (!p.report.empty()) r.report = p.report;
    if (!p.convergence.empty()) r.convergence = p.convergence;
    r.finished = p.finished;
  }

  // Running records that no worker of this process holds: at start every one (the process that ran
  // them is gone), later any that something left behind. A requested cancel lands; a job that was
  // running in max_attempts processes that died ends failed (a poison job: it would take the next one
  // down too); the rest are queued again and resume from their checkpoint. Caller holds dbMutex_.
  void reconcileLocked() {
    std::vector<std::pair<std::string, std::pair<int, bool>>> stranded;
    {
      Statement s(db_, "SELECT id, attempts, cancel_requested FROM jobs WHERE state = 'running'");
      while (s.step()) {
        const std::string id = s.text(0);
        if (!owned_.count(id) && !pending_.count(id))
          stranded.push_back({id, {static_cast<int>(s.integer(1)), s.integer(2) != 0}});
      }
    }
    if (stranded.empty()) return;
    reported([&] {
      Transaction tx(*this);
      for (const auto& [id, info] : stranded) {
        const auto [attempts, cancelRequested] = info;
        if (cancelRequested) {
          Statement u(db_, "UPDATE jobs SET state = 'cancelled', finished = ?, error = 'cancelled' WHERE id = ?");
          u.bind(1, unixNow()).bind(2, id);
          u.step();
        } else if (attempts >= options_.max_attempts) {
          Statement u(db_,
                      "UPDATE jobs SET state = 'failed', finished = ?, error_code = 'attempts_exhausted', error = ? "
                      "WHERE id = ?");
          u.bind(1, unixNow())
              .bind(2, "the server stopped while rendering this job on each of its " + std::to_string(attempts) +
                           " attempts (a crash or an out-of-memory kill, every time); it is not retried")
              .bind(3, id);
          u.step();
        } else {
          Statement u(db_, "UPDATE jobs SET state = 'queued' WHERE id = ?");
          u.bind(1, id);
          u.step();
        }
      }
      tx.commit();
    });
    {
      std::lock_guard w(wakeMutex_);
      ++queuedHint_;
    }
    wake_.notify_all();
  }

  void recover() {
    std::lock_guard lock(dbMutex_);
    try {
      reconcileLocked();
    } catch (const StorageFailure&) {
      // A full disk at start: the server still starts (reads work); the maintenance thread retries.
    }
  }

  // The maintenance thread: retries the writes kept in memory, re-checks the running records, and
  // while the database fails with nothing pending, probes it with a one-row write (its success is what
  // tells StorageHealth the disk is back).
  void maintain() {
    std::unique_lock w(wakeMutex_);
    while (!closing_) {
      wake_.wait_for(w, options_.maintenance_interval, [&] { return closing_; });
      if (closing_) break;
      w.unlock();
      try {
        std::lock_guard lock(dbMutex_);
        const bool hadPending = !pending_.empty();
        flushPendingLocked();
        reconcileLocked();
        if (!hadPending && options_.storage && options_.storage->failing(StorageArea::Database)) {
          reported([&] {
            Transaction tx(*this);
            Statement s(db_, "INSERT OR REPLACE INTO meta (key, value) VALUES ('probe', ?)");
            s.bind(1, std::to_string(unixNow()));
            s.step();
            tx.commit();
          });
        }
      } catch (const std::exception&) {
        // Reported where it failed; the next round tries again.
      }
      w.lock();
    }
  }

  std::optional<JobRecord> tryClaim() {
    std::lock_guard lock(dbMutex_);
    std::optional<JobRecord> rec;
    reported([&] {
      Transaction tx(*this);
      {
        Statement s(db_, (std::string("SELECT ") + kColumns +
                          " FROM jobs WHERE state = 'queued' ORDER BY priority DESC, seq LIMIT 1")
                             .c_str());
        if (!s.step()) return;
        rec = readRecord(s);
      }
      rec->state = JobState::Running;
      rec->started = unixNow();
      rec->attempts += 1;
      // The error of an attempt given back (retryLater) is history once the job runs again; `retries`
      // keeps the count.
      rec->error.clear();
      rec->error_code.clear();
      Statement u(db_,
                  "UPDATE jobs SET state = 'running', started = ?, attempts = ?, error = '', error_code = '' WHERE id = ?");
      u.bind(1, rec->started).bind(2, std::int64_t(rec->attempts)).bind(3, rec->id);
      u.step();
      tx.commit();
    });
    if (!rec) return std::nullopt;
    owned_.insert(rec->id);
    {
      std::lock_guard l(liveMutex_);
      Live& live = live_[rec->id];
      live.report = rec->report;
      live.convergence = rec->convergence;
    }
    return rec;
  }

  void overlayLive(JobRecord& r) {
    std::lock_guard lock(liveMutex_);
    auto it = live_.find(r.id);
    if (it == live_.end()) return;
    if (!it->second.report.empty()) r.report = it->second.report;
    if (!it->second.convergence.empty()) r.convergence = it->second.convergence;
  }

  void broadcast(const JobEvent& e) {
    // Callbacks run outside subMutex_, so one may subscribe or unsubscribe without deadlock.
    std::vector<std::shared_ptr<Sub>> targets;
    {
      std::lock_guard lock(subMutex_);
      for (auto& s : subs_)
        if (s->id == e.id) targets.push_back(s);
    }
    for (auto& s : targets) {
      std::lock_guard lock(s->mutex);
      if (s->alive) s->callback(e);
    }
  }

  EmbeddedQueueOptions options_;
  sqlite3* db_ = nullptr;
  std::mutex dbMutex_;

  std::mutex wakeMutex_;
  std::condition_variable wake_;
  std::size_t queuedHint_ = 1;  // 1: check the table once at start (recovered jobs)
  bool stopping_ = false;  // guarded by wakeMutex_
  bool closing_ = false;   // guarded by wakeMutex_: the maintenance thread ends

  // Guarded by dbMutex_: the jobs this process's workers hold, and their writes the disk refused.
  std::set<std::string> owned_;
  std::map<std::string, Pending> pending_;
  std::thread maintenance_;

  std::mutex liveMutex_;
  std::unordered_map<std::string, Live> live_;

  std::mutex subMutex_;
  std::list<std::shared_ptr<Sub>> subs_;

  std::mutex handlerMutex_;
  std::function<void(const std::string&)> cancelHandler_;
};

}  // namespace

std::unique_ptr<JobQueue> makeEmbeddedQueue(const EmbeddedQueueOptions& options) {
  return std::make_unique<EmbeddedQueue>(options);
}

}  // namespace lucent::server
