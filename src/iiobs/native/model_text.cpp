// Native handles from Pinocchio's text serialisation of a model (Model.saveToString()): kept
// apart from the algorithms so that the two compile in parallel.
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <exception>
#include <string>

#include "handle.hpp"

extern "C" {

// 0 on failure
std::int64_t iiobs_create(const char* text, std::int64_t size) {
  try {
    pinocchio::Model model;
    model.loadFromString(std::string(text, static_cast<std::size_t>(size)));
    return reinterpret_cast<std::int64_t>(new iiobs::Handle(model));
  } catch (const std::exception&) {
    return 0;
  }
}

// A copy of handle h with its own data, for a run or an estimator that may step in another
// thread than the others of its model.
std::int64_t iiobs_clone(std::int64_t h) {
  return reinterpret_cast<std::int64_t>(new iiobs::Handle(iiobs::H(h).model));
}

void iiobs_destroy(std::int64_t h) { delete reinterpret_cast<iiobs::Handle*>(h); }

}  // extern "C"
