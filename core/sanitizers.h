#pragma once
/// DIFFTOP_ASAN is defined (to 1) when the translation unit is compiled with AddressSanitizer, by GCC
/// (__SANITIZE_ADDRESS__) or by clang (__has_feature(address_sanitizer)): the one place that tells, for
/// code and tests that must behave differently under it (scripts/sanitize.sh).
#if defined(__SANITIZE_ADDRESS__)
#define DIFFTOP_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define DIFFTOP_ASAN 1
#endif
#endif
