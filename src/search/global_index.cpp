#include "search/global_index.h"

#include <cmath>
#include <stdexcept>

#include "core/error.h"

namespace inspire {

void check_fusion_options(const FusionOptions& o) {
  for (float w : {o.d3_weight, o.d2_weight, o.panorama_weight})
    if (!(w >= 0) || !std::isfinite(w)) throw InputError("fusion: weights must be finite and >= 0");
  if (!(o.d3_weight + o.d2_weight + o.panorama_weight > 0)) throw InputError("fusion: every weight is 0");
  if (!(o.panorama_scale > 0) || !std::isfinite(o.panorama_scale)) throw InputError("fusion: panorama_scale must be > 0");
}

struct GlobalIndex::Impl {
  FusionOptions options;
  SignatureIndex d3, d2;
  PanoramaIndex panorama;
  int count = 0;
  bool all_panoramas = true;
};

GlobalIndex::GlobalIndex(const FusionOptions& options) : impl_(std::make_unique<Impl>()) {
  check_fusion_options(options);
  impl_->options = options;
}
GlobalIndex::~GlobalIndex() = default;
GlobalIndex::GlobalIndex(GlobalIndex&&) noexcept = default;
GlobalIndex& GlobalIndex::operator=(GlobalIndex&&) noexcept = default;

void GlobalIndex::add(const Signature& d3, const Signature& d2, const Panorama& panorama) {
  impl_->d3.add(d3);
  impl_->d2.add(d2);
  if (panorama.empty()) impl_->all_panoramas = false;
  if (impl_->all_panoramas) impl_->panorama.add(panorama);
  ++impl_->count;
}

void GlobalIndex::commit() {
  impl_->d3.commit();
  impl_->d2.commit();
}

int GlobalIndex::size() const { return impl_->count; }
const FusionOptions& GlobalIndex::options() const { return impl_->options; }

bool GlobalIndex::fuses() const {
  const FusionOptions& o = impl_->options;
  return impl_->count > 0 && ((impl_->all_panoramas && o.panorama_weight > 0) || o.d2_weight > 0);
}

std::size_t GlobalIndex::d3_bytes() const { return impl_->d3.memory_bytes(); }
std::size_t GlobalIndex::d2_bytes() const { return impl_->d2.memory_bytes(); }
std::size_t GlobalIndex::panorama_bytes() const { return impl_->all_panoramas ? impl_->panorama.memory_bytes() : 0; }

std::vector<float> GlobalIndex::scan(const Signature& d3, const Signature& d2, const Panorama& panorama) const {
  const FusionOptions& o = impl_->options;
  std::vector<float> sim = impl_->d3.scan(d3);
  const bool with_panorama = impl_->all_panoramas && o.panorama_weight > 0 && !panorama.empty();
  const bool with_d2 = o.d2_weight > 0 && !d2.empty();
  if (!with_panorama && !with_d2) return sim;
  const float total = o.d3_weight + (with_d2 ? o.d2_weight : 0) + (with_panorama ? o.panorama_weight : 0);
  for (float& s : sim) s *= o.d3_weight / total;
  if (with_d2) {
    const std::vector<float> s2 = impl_->d2.scan(d2);
    for (std::size_t i = 0; i < sim.size(); ++i) sim[i] += o.d2_weight / total * s2[i];
  }
  if (with_panorama) {
    const std::vector<float> sp = impl_->panorama.scan(panorama, o.panorama_scale);
    for (std::size_t i = 0; i < sim.size(); ++i) sim[i] += o.panorama_weight / total * sp[i];
  }
  return sim;
}

std::vector<float> GlobalIndex::scan_d3(const Signature& d3) const { return impl_->d3.scan(d3); }
std::vector<float> GlobalIndex::scan_d2(const Signature& d2) const { return impl_->d2.scan(d2); }

std::vector<float> GlobalIndex::scan_panorama(const Panorama& panorama) const {
  if (!impl_->all_panoramas || impl_->count == 0) throw InputError("the library holds no panoramas for every model");
  return impl_->panorama.scan(panorama, impl_->options.panorama_scale);
}

}  // namespace inspire
