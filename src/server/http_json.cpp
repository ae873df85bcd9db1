#include "server/http_json.h"

#include <cmath>

#include "assembly/similarity.h"
#include "core/error.h"
#include "core/printable.h"

// After Eigen: <httplib.h> pulls in <resolv.h>, whose `_res` macro breaks Eigen's headers.
#include <httplib.h>

namespace inspire {

using json = nlohmann::json;

void reply_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(json_text(body), "application/json");
}

void reply_error(httplib::Response& res, int status, const std::string& message) {
  reply_json(res, status, json{{"error", message}, {"status", status}});
}

json body_object(const httplib::Request& req) {
  if (req.body.empty()) throw HttpError(400, "the request needs a JSON object body");
  json j = json::parse(req.body, nullptr, false);
  if (j.is_discarded()) throw HttpError(400, "the request body is not valid JSON");
  if (!j.is_object()) throw HttpError(400, "the request body must be a JSON object");
  return j;
}

std::string need_string(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) throw HttpError(400, std::string("missing field '") + key + "'");
  if (!it->is_string()) throw HttpError(400, std::string("field '") + key + "' must be a string");
  std::string s = it->get<std::string>();
  if (s.empty() || s.size() > 256) throw HttpError(400, std::string("field '") + key + "' must be 1 to 256 characters");
  return s;
}

std::optional<bool> opt_bool(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) return std::nullopt;
  if (!it->is_boolean()) throw HttpError(400, std::string("field '") + key + "' must be true or false");
  return it->get<bool>();
}

Eigen::Matrix4f parse_transform_json(const json& j) {
  if (!j.is_array() || j.size() != 16) throw HttpError(400, "field 'transform' must be an array of 16 numbers (column-major)");
  Eigen::Matrix4f m;
  for (int k = 0; k < 16; ++k) {
    if (!j[static_cast<std::size_t>(k)].is_number()) throw HttpError(400, "field 'transform' must contain only numbers");
    const double v = j[static_cast<std::size_t>(k)].get<double>();
    if (!std::isfinite(v) || std::abs(v) > 1e7) throw HttpError(400, "field 'transform' has a non-finite or huge entry");
    m(k % 4, k / 4) = static_cast<float>(v);
  }
  float scale = 1;
  try {
    scale = decompose_similarity(m, "field 'transform'").scale;
  } catch (const InputError& e) {
    throw HttpError(400, e.what());
  }
  if (scale < 1e-3f || scale > 1e3f) throw HttpError(400, "field 'transform' scales the part by more than 1000x");
  return m;
}

json transform_json(const Eigen::Matrix4f& m) {
  json a = json::array();
  for (int k = 0; k < 16; ++k) a.push_back(m(k % 4, k / 4));
  return a;
}

std::string sse(const std::string& event, const json& data) {
  return "event: " + event + "\ndata: " + json_text(data) + "\n\n";
}

}  // namespace inspire
