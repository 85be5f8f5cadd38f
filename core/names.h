// An enum's names: one table beside the enum, read both ways by the scene reader, the command
// line and the statistics.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace vdbm {

template <class E>
struct EnumName {
    const char* name;
    E value;
};

/// The name of `value` in `table` ("?" where it has none).
template <class E, size_t N>
constexpr const char* nameIn(const EnumName<E> (&table)[N], E value)
{
    for (const EnumName<E>& n : table)
        if (n.value == value) return n.name;
    return "?";
}

/// The value named `name` in `table`, into `out`; false where no entry has that name.
template <class E, size_t N>
bool valueIn(const EnumName<E> (&table)[N], const std::string& name, E& out)
{
    for (const EnumName<E>& n : table)
        if (name == n.name) {
            out = n.value;
            return true;
        }
    return false;
}

/// The table's names in order.
template <class E, size_t N>
std::vector<std::string> namesIn(const EnumName<E> (&table)[N])
{
    std::vector<std::string> names;
    for (const EnumName<E>& n : table) names.emplace_back(n.name);
    return names;
}

/// The table's names as a list for messages: "a, b, c".
template <class E, size_t N>
std::string listOf(const EnumName<E> (&table)[N])
{
    std::string list;
    for (const EnumName<E>& n : table) list += std::string(list.empty() ? "" : ", ") + n.name;
    return list;
}

}  // namespace vdbm
