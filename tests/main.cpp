// The tests' main: the reader service is forked before any test starts a thread, as the
// programs' mains do (core/isolate.h).
#include "core/isolate.h"

#include <gtest/gtest.h>

int main(int argc, char** argv)
{
    vdbm::startIsolatedReaders();
    ::testing::InitGoogleTest(&argc, argv);
    return RUN_ALL_TESTS();
}
