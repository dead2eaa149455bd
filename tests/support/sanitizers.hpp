// Which sanitizer this translation unit is built with. g++ defines __SANITIZE_ADDRESS__ and
// __SANITIZE_THREAD__; clang 14 defines neither and answers __has_feature() instead, so tests
// must not test the g++ macros alone (a clang ASan build would take the unsanitized branch).
#pragma once

#if defined(__SANITIZE_ADDRESS__)
#define TRIBORS_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define TRIBORS_UNDER_ASAN 1
#endif
#endif

#if defined(__SANITIZE_THREAD__)
#define TRIBORS_UNDER_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define TRIBORS_UNDER_TSAN 1
#endif
#endif

#if defined(TRIBORS_UNDER_ASAN) || defined(TRIBORS_UNDER_TSAN)
#define TRIBORS_UNDER_SANITIZER 1
#endif
