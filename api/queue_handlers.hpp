// api/queue_handlers: the run queue over HTTP, server side: the endpoints that `shpb worker --server`
// (runner/http_queue.hpp, the client) talks to, as plain functions over the store's SqliteQueue, so
// the HTTP queue has exactly the SQLite queue's semantics (leases, expiry requeue on claim, retries
// and parking, cancel, token checks, one computation per hash). Testable without sockets.
//
// Routes (JSON bodies and answers; errors {"errors": [{"path", "message"}]} with the JSON pointer of
// the offending body field; the bearer token of the rest of the API):
//   POST /api/queue/claim                 {"owner", "lease_s"}
//                                         200 {"claim": {"run_id", "token", "attempt", "hash", "scene",
//                                              "timeout_s", "lease_s", "static_strength_MPa"|null,
//                                              "kind": "dynamic"|"static"}|null,
//                                              "unfinished": bool}
//   POST /api/queue/runs/{id}/heartbeat   {"token", "lease_s"}                   200 {"ok": true}
//   PUT  /api/queue/runs/{id}/h5?token=T  the attempt's HDF5 file, raw bytes     200 {"bytes"}
//   POST /api/queue/runs/{id}/complete    {"token", "result", "h5": bool}        200 {"ok": true}
//   POST /api/queue/runs/{id}/fail        {"token", "error", "exit_status"|null} 200 {"ok": true}
//   POST /api/queue/runs/{id}/release     {"token"}                              200 {"ok": true}
// Tokens are 32 hex digits, random per claim (runner/sqlite_queue.hpp) and valid on their own run only.
// 409 (path "/token") is the queue's `false`: the token is not the run's current lease (another run's,
// taken over after an expiry, finished, cancelled); a refused token is never echoed. 404 (path "id"):
// no such run. 400: a bad body, nothing changed. 422 on complete (after the token, 409 first): the
// result fails the result schema under the run's kind (runner/result_schema.hpp: check_result; a
// dynamic run without its strength, too), one error per field at "/result/KEY"; nothing stored, the
// lease still held.
//
// The HDF5 upload is a request of its own, so that it can have its own, larger limit (--max-upload)
// and be streamed to disk (api/queue_routes.cpp) instead of held in memory. It needs Content-Length
// (411 otherwise), at most max_upload bytes (413), and a current lease (checked before a byte is read
// and again after the last). The bytes go to DATA/tmp/upload-ID-TOKEN.h5.partN; only a body received
// whole is renamed to DATA/tmp/upload-ID-TOKEN.h5 (a partial one is deleted: 400, nothing stored).
// complete with "h5": true takes that staged file over (SqliteQueue::complete renames it to
// DATA/runs/HASH.h5 under the write lock); a refused complete deletes it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include "api/handlers.hpp"

namespace shpb::api {

// The JSON routes under /api/queue/ (api/routes.cpp; dispatch() answers a runner::QueueUnavailable
// from any of them with 503).
HttpResponse handle_queue_claim(ServiceContext& ctx, const std::string& body);
HttpResponse handle_queue_heartbeat(ServiceContext& ctx, const std::string& id, const std::string& body);
HttpResponse handle_queue_complete(ServiceContext& ctx, const std::string& id, const std::string& body);
HttpResponse handle_queue_fail(ServiceContext& ctx, const std::string& id, const std::string& body);
HttpResponse handle_queue_release(ServiceContext& ctx, const std::string& id, const std::string& body);

// The HDF5 upload in its two halves around the transfer.
struct QueueUpload {
  std::string id;                            // {id} of the path
  std::map<std::string, std::string> query;  // token=T
  std::string authorization;
  std::optional<std::uint64_t> content_length;  // nothing: no Content-Length header (chunked)
};
// Before reading the body: the refusal (401, 404, 400, 411, 413, 409), or nothing when the transfer
// may start; then `part` is the file to write it to.
std::optional<HttpResponse> queue_upload_begin(ServiceContext& ctx, const QueueUpload& up, std::filesystem::path& part);
// After it: `received` bytes were written to `part`, `whole` when the transport read the body to its
// end. Renames the part to the staged upload (200) or deletes it (400 partial, 409 lease lost).
HttpResponse queue_upload_end(ServiceContext& ctx, const QueueUpload& up, const std::filesystem::path& part,
                              std::uint64_t received, bool whole);

// DATA/tmp/upload-ID-TOKEN.h5: where a whole upload waits for its complete.
std::filesystem::path staged_upload(const runner::DataDir& files, int64_t run_id, const std::string& token);

}  // namespace shpb::api
