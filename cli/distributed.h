// The render command over MPI ranks (`mpirun -np N vdbmarch render ...`, docs/mpi.md): one
// frame cut into bands of rows that the ranks take as they finish one (rank 0 gathers them and
// writes the outputs), or a sequence's frames dealt out the same way, each rank writing the
// frames it renders. Every rank runs the same command line; rank 0 alone speaks.
#pragma once

#include "cli/run.h"

namespace vdbm {

/// This process's place in an MPI job: rank `rank` of `size`, `localRank` of `localSize` on
/// its host.
struct MpiRanks {
    int rank = 0, size = 1, localRank = 0, localSize = 1;
};

/// MPI for the process's lifetime: started where an MPI launcher started this process (and
/// the build has MPI), else untouched (one rank of one). Ends MPI when destroyed.
class MpiSession {
public:
    MpiSession(int& argc, char**& argv);
    ~MpiSession();
    MpiSession(const MpiSession&) = delete;
    MpiSession& operator=(const MpiSession&) = delete;
    const MpiRanks& ranks() const { return mRanks; }

private:
    MpiRanks mRanks;
    bool mStarted = false;
};

/// Renders the command (one frame, or o.frames) over the ranks; every rank calls it with the
/// same options. Returns the exit status: 1 where a rank failed, rank 0 having said which and
/// why, no output of the frame written.
int renderOverRanks(const MpiRanks& ranks, const RenderOptions& o);

}  // namespace vdbm
