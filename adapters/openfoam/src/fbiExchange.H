// fbi exchange protocol, adapter side (see docs/exchange-protocol.md).
//
// Plain C++11 over POSIX, no OpenFOAM types: frames of little-endian bytes
// (Writer/Reader) and one rank's connection to the sidecar (Link) over a
// named-pipe pair or an exchange directory. Every wait has a deadline and
// checks that the peer process is alive, so a crashed sidecar never leaves
// the solver hanging. Failures throw fbi::ExchangeError with a message fit
// for the user.

#ifndef fbiExchange_H
#define fbiExchange_H

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace fbi
{

// "FBIX" read as a little-endian u32.
const std::uint32_t frameMagic = 0x58494246u;
const std::uint16_t protocolVersion = 1;
const std::size_t headerBytes = 16;
// Refuse frames above 16 GiB: a corrupt length must not allocate the machine.
const std::uint64_t maxPayloadBytes = std::uint64_t(1) << 34;

enum Kind : std::uint16_t
{
    kindHello = 1,
    kindCellRequest = 2,
    kindVelocities = 3,
    kindSources = 4,
    kindError = 5,
    kindGoodbye = 6
};

enum Role : std::uint32_t
{
    roleAdapter = 1,
    roleSidecar = 2
};

const char* kindName(std::uint16_t kind);

class ExchangeError : public std::runtime_error
{
public:
    explicit ExchangeError(const std::string& msg) : std::runtime_error(msg) {}
};

// Builds one frame: header, then payload appended by the put* calls.
class Writer
{
    std::vector<char> buf_;

public:
    explicit Writer(std::uint16_t kind, std::size_t payloadHint = 0);
    void putU32(std::uint32_t v);
    void putU64(std::uint64_t v);
    void putF64(double v);
    void putString(const std::string& s);
    // Fills in the payload length; returns the complete frame.
    const std::vector<char>& finish();
};

// Reads a payload; every get checks the remaining length.
class Reader
{
    const char* p_;
    const char* end_;
    std::uint16_t kind_;

    void need(std::size_t n) const;

public:
    Reader(std::uint16_t kind, const std::vector<char>& payload);
    std::uint32_t getU32();
    std::uint64_t getU64();
    double getF64();
    std::string getString();
    // A count of items of `itemBytes` each, checked against what is left.
    std::uint64_t getCount(std::size_t itemBytes);
    void expectEnd() const;
};

struct Frame
{
    std::uint16_t kind;
    std::vector<char> payload;
};

enum class Mode
{
    pipe,
    file
};

// One rank's connection, adapter side.
class Link
{
    Mode mode_;
    // The exchange directory (0700 when fbi creates it) and this rank's
    // directory in it (always 0700; FIFOs and frame files 0600).
    std::string dir_;
    std::string rankDir_;
    double timeout_;
    int rfd_;
    int wfd_;
    std::uint64_t seqOut_;
    std::uint64_t seqIn_;
    std::vector<char> inBuf_;
    std::size_t inPos_;
    int peerPid_;
    bool broken_;

    std::string describe() const;
    void checkPeer(const char* waitingFor) const;
    void readExact(char* dst, std::size_t n, double deadline, const char* what);
    void writeAll(const char* src, std::size_t n, double deadline);
    void writeFile(const std::vector<char>& frame);
    std::vector<char> readFile(double deadline, const char* what);

public:
    // Creates the rank directory (and FIFOs) when missing and opens them;
    // waits at most `timeout` seconds for the sidecar to open its ends.
    Link(Mode mode, const std::string& dir, int rank, double timeout);
    ~Link();
    Link(const Link&) = delete;
    Link& operator=(const Link&) = delete;

    void send(const std::vector<char>& frame);
    // Waits up to the timeout for one frame; `what` names it in errors.
    Frame recv(const char* what);
    // The sidecar's pid, checked for liveness while waiting (0: unknown).
    void setPeer(int pid) { peerPid_ = pid; }
    // True after a transport failure: no further frames will be sent.
    bool broken() const { return broken_; }
    const std::string& rankDir() const { return rankDir_; }
};

Mode parseMode(const std::string& s);
std::string hostName();

} // namespace fbi

#endif
