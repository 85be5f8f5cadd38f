// The render command over MPI ranks, in a build without MPI: refused where an MPI launcher
// started several ranks (each would render the whole job into the same files).
#include "cli/distributed.h"

#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace vdbm {

MpiSession::MpiSession(int&, char**&)
{
    const char* size = std::getenv("OMPI_COMM_WORLD_SIZE");
    if (!size) size = std::getenv("PMI_SIZE");
    if (!size || std::atoi(size) <= 1) return;
    const char* rank = std::getenv("OMPI_COMM_WORLD_RANK");
    if (!rank) rank = std::getenv("PMI_RANK");
    if (!rank || std::atoi(rank) == 0)
        std::fprintf(stderr,
                     "vdbmarch: started as one of %s MPI ranks, but this build has no MPI "
                     "(configure with VDBMARCH_MPI=ON and Open MPI)\n",
                     size);
    std::exit(2);
}

MpiSession::~MpiSession() = default;

int renderOverRanks(const MpiRanks&, const RenderOptions&)
{
    throw std::logic_error("this build has no MPI");
}

}  // namespace vdbm
