/*---------------------------------------------------------------------------*\
Class
    Foam::fv::fbiMomentumSource

Description
    Penalty momentum source driven by the fbi beam sidecar.

    Once per time step (the first outer corrector; later correctors reuse
    the values) the option sends the velocities of the cells the sidecar
    asked for and receives, per coupled cell c, an implicit coefficient
    kappa_c >= 0 [1/s] and an explicit source su_c [m/s^2], both per unit
    volume of the kinematic momentum equation. It adds

        fvm::Sp(-kappa, U) + su

    to the fvOptions matrix, which the solvers put on the right of `==`:
    the diagonal of the momentum matrix grows by kappa_c V_c, so the
    penalty is implicit and unconditionally stable. With
    kappa_c = eps L_c/(rho V_c) and su_c = eps b_c/(rho V_c) this is the
    penalty -(eps/rho)(L_c u_c - b_c)/V_c of the fbi coupling.

    Each MPI rank talks to the sidecar over its own link (FIFO pair or
    directory <dir>/rank<r>) and announces the global index of each of its
    cells (constant/polyMesh/cellProcAddressing), so the sidecar works on
    the undecomposed mesh. The protocol: docs/exchange-protocol.md.

    No coupling logic lives here: it only marshals flat buffers.

Usage
    system/fvOptions (or constant/fvOptions):
    \verbatim
    fbiCoupling
    {
        type        fbiMomentumSource;
        mode        pipe;           // pipe (default) | file
        dir         "fbi-exchange"; // relative to the (undecomposed) case
        timeout     60;             // s, per wait for the sidecar
        fields      (U);            // the velocity field (default (U))
    }
    \endverbatim
    and in system/controlDict: libs ("libfbiMomentumSource.so");

\*---------------------------------------------------------------------------*/

#ifndef fbiMomentumSource_H
#define fbiMomentumSource_H

#include "fvOption.H"
#include "volFields.H"
#include "fbiExchange.H"

#include <memory>

namespace Foam
{
namespace fv
{

class fbiMomentumSource
:
    public option
{
    // Connection to the sidecar (this rank's link).
    std::unique_ptr<fbi::Link> link_;

    // Local cells whose velocities go out each step, in request order.
    labelList request_;

    // Local cells currently carrying a nonzero kappa/su.
    labelList sourceCells_;

    // Implicit coefficient [1/s] and explicit source [m/s^2] per cell.
    volScalarField::Internal kappa_;
    volVectorField::Internal su_;

    // Time index of the last exchange (-1: none yet).
    label exchangedIndex_;

    // U of the requested cells after the latest corrector (the goodbye
    // sends it: the field itself is gone when the options are destroyed).
    List<vector> latestU_;


    void connect();
    labelList readCellRequest(const fbi::Frame& f) const;
    void applySources(const fbi::Frame& f, label timeIndex);
    void exchange(const volVectorField& U);
    void fail(const std::string& msg);

public:

    TypeName("fbiMomentumSource");

    fbiMomentumSource
    (
        const word& name,
        const word& modelType,
        const dictionary& dict,
        const fvMesh& mesh
    );

    fbiMomentumSource(const fbiMomentumSource&) = delete;
    void operator=(const fbiMomentumSource&) = delete;

    // Sends goodbye when the solver ends normally.
    virtual ~fbiMomentumSource();

    virtual void addSup(fvMatrix<vector>& eqn, const label fieldi);

    // Keeps U of the requested cells after each corrector (latestU_).
    virtual void correct(volVectorField& U);

    // Compressible variants are refused rather than silently ignored.
    virtual void addSup
    (
        const volScalarField& rho,
        fvMatrix<vector>& eqn,
        const label fieldi
    );
    virtual void addSup
    (
        const volScalarField& alpha,
        const volScalarField& rho,
        fvMatrix<vector>& eqn,
        const label fieldi
    );

    virtual bool read(const dictionary& dict);
};

} // namespace fv
} // namespace Foam

#endif
