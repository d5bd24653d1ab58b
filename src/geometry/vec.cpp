#include "geometry/vec.h"

#include <iomanip>

namespace penumbra {

std::ostream& operator<<(std::ostream& os, const Vec3& v) {
  const auto old = os.precision(17);
  os << '(' << v.x << ", " << v.y << ", " << v.z << ')';
  os.precision(old);
  return os;
}

std::ostream& operator<<(std::ostream& os, const Vec2& v) {
  const auto old = os.precision(17);
  os << '(' << v.x << ", " << v.y << ')';
  os.precision(old);
  return os;
}

}  // namespace penumbra
