/*---------------------------------------------------------------------------*\
    fbiMomentumSource: see fbiMomentumSource.H and docs/exchange-protocol.md.
\*---------------------------------------------------------------------------*/

#include "fbiMomentumSource.H"
#include "fvMatrices.H"
#include "fvmSup.H"
#include "labelIOList.H"
#include "Pstream.H"
#include "addToRunTimeSelectionTable.H"

#include <cmath>
#include <unistd.h>

namespace Foam
{
namespace fv
{
    defineTypeNameAndDebug(fbiMomentumSource, 0);
    addToRunTimeSelectionTable(option, fbiMomentumSource, dictionary);
}
}


namespace
{

// Keywords the option understands; anything else is a typo worth naming.
const char* const knownKeys[] =
    {"type", "active", "mode", "dir", "timeout", "fields", "log"};

void checkKeywords(const Foam::dictionary& d, const Foam::word& coeffsName)
{
    for (const Foam::word& key : d.toc())
    {
        bool ok = key == coeffsName;
        for (const char* k : knownKeys)
        {
            ok = ok || key == k;
        }
        if (!ok)
        {
            FatalIOErrorInFunction(d)
                << "unknown keyword '" << key << "' in fbiMomentumSource "
                << d.name() << "; known: type active mode dir timeout fields"
                << Foam::exit(Foam::FatalIOError);
        }
    }
}

} // namespace


// * * * * * * * * * * * * * * * * Constructor * * * * * * * * * * * * * * //

Foam::fv::fbiMomentumSource::fbiMomentumSource
(
    const word& name,
    const word& modelType,
    const dictionary& dict,
    const fvMesh& mesh
)
:
    option(name, modelType, dict, mesh),
    kappa_
    (
        IOobject
        (
            name + ":kappa",
            mesh.time().timeName(),
            mesh,
            IOobject::NO_READ,
            IOobject::NO_WRITE,
            false
        ),
        mesh,
        dimensionedScalar(dimless/dimTime, Zero)
    ),
    su_
    (
        IOobject
        (
            name + ":su",
            mesh.time().timeName(),
            mesh,
            IOobject::NO_READ,
            IOobject::NO_WRITE,
            false
        ),
        mesh,
        dimensionedVector(dimVelocity/dimTime, Zero)
    ),
    exchangedIndex_(-1)
{
    checkKeywords(dict_, modelType + "Coeffs");
    if (&coeffs_ != &dict_)
    {
        checkKeywords(coeffs_, modelType + "Coeffs");
    }
    fieldNames_ = coeffs_.lookupOrDefault<wordList>("fields", wordList(1, word("U")));
    if (fieldNames_.size() != 1)
    {
        FatalIOErrorInFunction(coeffs_)
            << "fbiMomentumSource " << name_ << " couples exactly one "
            << "velocity field, got fields " << fieldNames_
            << exit(FatalIOError);
    }
    applied_.setSize(fieldNames_.size(), false);
    connect();
}


Foam::fv::fbiMomentumSource::~fbiMomentumSource()
{
    if (!link_ || link_->broken())
    {
        return;
    }
    try
    {
        // The final time and U of the requested cells at it (from the
        // last corrector): the sidecar's last monitor row needs the fluid.
        const std::size_t n =
            latestU_.size() == request_.size() ? latestU_.size() : 0;
        fbi::Writer w(fbi::kindGoodbye, 8 + (n ? 8 + 24*n : 0));
        w.putF64(mesh_.time().value());
        if (n)
        {
            w.putU64(std::uint64_t(n));
            for (const vector& u : latestU_)
            {
                w.putF64(u.x());
                w.putF64(u.y());
                w.putF64(u.z());
            }
        }
        link_->send(w.finish());
    }
    catch (...)
    {
        // The sidecar is gone already; nothing is left to tell it.
    }
}


// * * * * * * * * * * * * * * * Private members * * * * * * * * * * * * * //

void Foam::fv::fbiMomentumSource::fail(const std::string& msg)
{
    // Tell the sidecar why, when the link still works.
    if (link_ && !link_->broken())
    {
        try
        {
            fbi::Writer w(fbi::kindError, msg.size() + 4);
            w.putString(msg);
            link_->send(w.finish());
        }
        catch (...)
        {}
    }
    FatalErrorInFunction
        << "fbiMomentumSource '" << name_ << "' (rank " << Pstream::myProcNo()
        << "): " << msg.c_str() << exit(FatalError);
}


void Foam::fv::fbiMomentumSource::connect()
{
    const word modeName(coeffs_.lookupOrDefault<word>("mode", "pipe"));
    fileName dir(coeffs_.lookupOrDefault<fileName>("dir", "fbi-exchange"));
    const scalar timeout = coeffs_.lookupOrDefault<scalar>("timeout", 60);
    dir.expand();
    if (!dir.isAbsolute())
    {
        // Every rank resolves against the undecomposed case.
        dir = mesh_.time().globalPath()/dir;
    }
    if (!(timeout > 0))
    {
        FatalIOErrorInFunction(coeffs_)
            << "timeout must be > 0 s, got " << timeout << exit(FatalIOError);
    }

    const label nCells = mesh_.nCells();
    labelList globalIds;
    if (Pstream::parRun())
    {
        // decomposePar's map from this processor's cells to the whole mesh.
        labelIOList addr
        (
            IOobject
            (
                "cellProcAddressing",
                mesh_.facesInstance(),
                polyMesh::meshSubDir,
                mesh_,
                IOobject::MUST_READ,
                IOobject::NO_WRITE,
                false
            )
        );
        if (addr.size() != nCells)
        {
            FatalErrorInFunction
                << addr.objectPath() << " has " << addr.size()
                << " entries for " << nCells << " cells" << exit(FatalError);
        }
        globalIds.transfer(addr);
    }

    try
    {
        link_.reset
        (
            new fbi::Link
            (
                fbi::parseMode(modeName), dir, Pstream::myProcNo(), timeout
            )
        );
        Info<< "fbiMomentumSource " << name_ << ": " << modeName
            << " exchange in " << dir << ", timeout " << timeout << " s"
            << endl;

        const std::string host = fbi::hostName();
        fbi::Writer w(fbi::kindHello, 64 + 4*globalIds.size());
        w.putU32(fbi::roleAdapter);
        w.putU32(std::uint32_t(Pstream::myProcNo()));
        w.putU32(std::uint32_t(Pstream::nProcs()));
        w.putU32(std::uint32_t(getpid()));
        w.putU64(std::uint64_t(nCells));
        w.putF64(mesh_.time().value());
        w.putString(host);
        w.putU32(globalIds.empty() ? 0 : 1);
        for (const label g : globalIds)
        {
            w.putU32(std::uint32_t(g));
        }
        link_->send(w.finish());

        fbi::Frame f = link_->recv("the sidecar's hello");
        if (f.kind != fbi::kindHello)
        {
            fail
            (
                std::string("expected the sidecar's hello, got a ")
              + fbi::kindName(f.kind) + " frame"
            );
        }
        fbi::Reader r(f.kind, f.payload);
        const std::uint32_t role = r.getU32();
        r.getU32();
        r.getU32();
        const int pid = int(r.getU32());
        r.getU64();
        r.getF64();
        const std::string peerHost = r.getString();
        r.getU32();
        r.expectEnd();
        if (role != fbi::roleSidecar)
        {
            fail("the peer's hello does not come from a sidecar");
        }
        // Liveness checks by pid only make sense on the same machine.
        link_->setPeer(peerHost == host ? pid : 0);

        f = link_->recv("the sidecar's first cell request");
        if (f.kind == fbi::kindError)
        {
            fbi::Reader e(f.kind, f.payload);
            fail("the sidecar reported: " + e.getString());
        }
        if (f.kind != fbi::kindCellRequest)
        {
            fail
            (
                std::string("expected a cell request, got a ")
              + fbi::kindName(f.kind) + " frame"
            );
        }
        request_ = readCellRequest(f);
    }
    catch (const fbi::ExchangeError& e)
    {
        fail(e.what());
    }
}


Foam::labelList Foam::fv::fbiMomentumSource::readCellRequest
(
    const fbi::Frame& f
) const
{
    fbi::Reader r(f.kind, f.payload);
    const std::uint64_t n = r.getCount(4);
    labelList cells(static_cast<label>(n));
    const std::uint32_t nCells = std::uint32_t(mesh_.nCells());
    for (label i = 0; i < label(n); ++i)
    {
        const std::uint32_t c = r.getU32();
        if (c >= nCells)
        {
            throw fbi::ExchangeError
            (
                "cell request entry " + std::to_string(i) + " is cell "
              + std::to_string(c) + ", but this rank has "
              + std::to_string(nCells) + " cells"
            );
        }
        cells[i] = label(c);
    }
    r.expectEnd();
    return cells;
}


void Foam::fv::fbiMomentumSource::applySources
(
    const fbi::Frame& f,
    label timeIndex
)
{
    fbi::Reader r(f.kind, f.payload);
    const std::uint64_t ti = r.getU64();
    if (ti != std::uint64_t(timeIndex))
    {
        throw fbi::ExchangeError
        (
            "sources are for time step " + std::to_string(ti)
          + ", the solver is at step " + std::to_string(timeIndex)
        );
    }
    const std::uint64_t n = r.getCount(4 + 8 + 24);
    const std::uint32_t nCells = std::uint32_t(mesh_.nCells());

    for (const label c : sourceCells_)
    {
        kappa_[c] = 0;
        su_[c] = Zero;
    }
    sourceCells_.setSize(label(n));
    for (label i = 0; i < label(n); ++i)
    {
        const std::uint32_t c = r.getU32();
        if (c >= nCells)
        {
            throw fbi::ExchangeError
            (
                "sources entry " + std::to_string(i) + " is cell "
              + std::to_string(c) + ", but this rank has "
              + std::to_string(nCells) + " cells"
            );
        }
        sourceCells_[i] = label(c);
    }
    // A cell listed twice accumulates, so several pieces may share a cell.
    scalarField k(static_cast<label>(n));
    for (label i = 0; i < label(n); ++i)
    {
        k[i] = r.getF64();
        if (!(k[i] >= 0) || !std::isfinite(k[i]))
        {
            throw fbi::ExchangeError
            (
                "sources entry " + std::to_string(i) + " (cell "
              + std::to_string(sourceCells_[i]) + "): kappa = "
              + std::to_string(k[i]) + " must be finite and >= 0"
            );
        }
    }
    for (label i = 0; i < label(n); ++i)
    {
        vector s;
        s.x() = r.getF64();
        s.y() = r.getF64();
        s.z() = r.getF64();
        if (!std::isfinite(s.x()) || !std::isfinite(s.y()) || !std::isfinite(s.z()))
        {
            throw fbi::ExchangeError
            (
                "sources entry " + std::to_string(i) + " (cell "
              + std::to_string(sourceCells_[i]) + "): su is not finite"
            );
        }
        kappa_[sourceCells_[i]] += k[i];
        su_[sourceCells_[i]] += s;
    }
    r.expectEnd();
}


void Foam::fv::fbiMomentumSource::correct(volVectorField& U)
{
    latestU_.setSize(request_.size());
    forAll(request_, i)
    {
        latestU_[i] = U[request_[i]];
    }
}


void Foam::fv::fbiMomentumSource::exchange(const volVectorField& U)
{
    const Time& time = mesh_.time();
    const label ti = time.timeIndex();

    fbi::Writer w(fbi::kindVelocities, 32 + 24*request_.size());
    w.putU64(std::uint64_t(ti));
    w.putF64(time.value());
    w.putF64(time.deltaTValue());
    w.putU64(std::uint64_t(request_.size()));
    for (const label c : request_)
    {
        const vector& u = U[c];
        w.putF64(u.x());
        w.putF64(u.y());
        w.putF64(u.z());
    }
    link_->send(w.finish());

    // A cell request may precede the sources: it applies from the next step.
    labelList next;
    bool haveNext = false;
    for (;;)
    {
        const fbi::Frame f = link_->recv("the sources of this time step");
        if (f.kind == fbi::kindSources)
        {
            applySources(f, ti);
            break;
        }
        if (f.kind == fbi::kindCellRequest)
        {
            next = readCellRequest(f);
            haveNext = true;
            continue;
        }
        if (f.kind == fbi::kindError)
        {
            fbi::Reader e(f.kind, f.payload);
            throw fbi::ExchangeError("the sidecar reported: " + e.getString());
        }
        if (f.kind == fbi::kindGoodbye)
        {
            throw fbi::ExchangeError
            (
                "the sidecar said goodbye at time step " + std::to_string(ti)
              + " before the solver finished"
            );
        }
        throw fbi::ExchangeError
        (
            std::string("unexpected ") + fbi::kindName(f.kind)
          + " frame while waiting for sources"
        );
    }
    if (haveNext)
    {
        request_.transfer(next);
    }
}


// * * * * * * * * * * * * * * * Member Functions  * * * * * * * * * * * * //

void Foam::fv::fbiMomentumSource::addSup
(
    fvMatrix<vector>& eqn,
    const label fieldi
)
{
    const label ti = mesh_.time().timeIndex();
    if (ti != exchangedIndex_)
    {
        try
        {
            exchange(eqn.psi());
        }
        catch (const fbi::ExchangeError& e)
        {
            fail(e.what());
        }
        exchangedIndex_ = ti;
    }
    // The fvOptions matrix sits on the right of `==`: Sp(-kappa) adds
    // +kappa V to the momentum diagonal, an implicit sink towards su/kappa.
    eqn += fvm::Sp(-kappa_, eqn.psi());
    eqn += su_;
}


void Foam::fv::fbiMomentumSource::addSup
(
    const volScalarField& rho,
    fvMatrix<vector>& eqn,
    const label fieldi
)
{
    FatalErrorInFunction
        << "fbiMomentumSource " << name_ << " supports incompressible "
        << "solvers (pimpleFoam, pisoFoam, simpleFoam) only"
        << exit(FatalError);
}


void Foam::fv::fbiMomentumSource::addSup
(
    const volScalarField& alpha,
    const volScalarField& rho,
    fvMatrix<vector>& eqn,
    const label fieldi
)
{
    addSup(rho, eqn, fieldi);
}


bool Foam::fv::fbiMomentumSource::read(const dictionary& dict)
{
    // The connection is fixed for the run; re-reading changes nothing.
    return option::read(dict);
}
