// cogdrive/core/fields.h — one field list per options struct. An options struct derives from
// Fields<Self> and defines
//   template <class Self, class F> static void VisitFields(Self& o, F& f);
// calling f("name", o.field) once per field (nested ones as "part.name"); ForEachField(f)
// then visits them, writable or const. Config files are read and written through it
// (sim/batch.h), so a field added to the list is read, written and round-trip tested at once.
#pragma once

#include <string>

namespace cogdrive {

template <class Derived>
struct Fields {
  template <class F>
  void ForEachField(F&& f) {
    Derived::VisitFields(static_cast<Derived&>(*this), f);
  }
  template <class F>
  void ForEachField(F&& f) const {
    Derived::VisitFields(static_cast<const Derived&>(*this), f);
  }
};

// Inside a VisitFields: visits a nested options struct's fields as "prefix.name".
template <class Sub, class F>
void VisitNested(const char* prefix, Sub& sub, F& f) {
  sub.ForEachField([&](const char* name, auto& v) { f((std::string(prefix) + "." + name).c_str(), v); });
}

}  // namespace cogdrive
