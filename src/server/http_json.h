// The HTTP API's JSON conventions (server/server.h): errors as {"error", "status"} bodies,
// request bodies as JSON objects with checked fields, transforms as 16 column-major numbers,
// server-sent events. Stateless functions; reentrant.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <optional>
#include <stdexcept>
#include <string>

namespace httplib {
struct Request;
struct Response;
}  // namespace httplib

namespace inspire {

// A request that cannot be served: becomes a JSON error with this status.
struct HttpError : std::runtime_error {
  int status;
  HttpError(int s, const std::string& m) : std::runtime_error(m), status(s) {}
};

// The client went away while an event stream was being written.
struct StreamClosed {};

// `body` as the reply, with Cache-Control: no-store.
void reply_json(httplib::Response& res, int status, const nlohmann::json& body);
// {"error": message, "status": status}.
void reply_error(httplib::Response& res, int status, const std::string& message);

// The request body as a JSON object; HttpError 400 when it is empty, not JSON or not an object.
nlohmann::json body_object(const httplib::Request& req);
// j[key] as a string of 1 to 256 characters; HttpError 400 naming the field otherwise.
std::string need_string(const nlohmann::json& j, const char* key);
// j[key] when present; HttpError 400 when it is present but not a boolean.
std::optional<bool> opt_bool(const nlohmann::json& j, const char* key);

// 16 numbers, column-major (three.js Matrix4.elements): a similarity as decompose_similarity
// accepts it at its default tolerance, the CLI's --transform rule (the UI's matrices, from the
// gizmo's position, quaternion and uniform scale, carry float noise only: |R^T R - I| <= 3e-7
// over 60,000 simulated edits, last row exact), scaling by 1e-3 to 1e3. HttpError 400 otherwise.
Eigen::Matrix4f parse_transform_json(const nlohmann::json& j);
nlohmann::json transform_json(const Eigen::Matrix4f& m);

// One server-sent event: "event: <event>\ndata: <json>\n\n".
std::string sse(const std::string& event, const nlohmann::json& data);

}  // namespace inspire
