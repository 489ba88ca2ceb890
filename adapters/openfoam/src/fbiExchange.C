// fbi exchange protocol, adapter side: framing and transports.
// The byte layout is specified in docs/exchange-protocol.md and mirrored by
// src/sidecar/protocol.rs; keep both in step.

#include "fbiExchange.H"

#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>

#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

namespace fbi
{

namespace
{

double now()
{
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return double(ts.tv_sec) + 1e-9*double(ts.tv_nsec);
}

void sleepSeconds(double s)
{
    timespec ts;
    ts.tv_sec = time_t(s);
    ts.tv_nsec = long((s - double(ts.tv_sec))*1e9);
    nanosleep(&ts, nullptr);
}

std::string seconds(double s)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g s", s);
    return std::string(buf);
}

std::string errnoText(int e)
{
    return std::string(std::strerror(e));
}

// Refuses what another user owns in the exchange (a FIFO, frame file or
// directory planted to read or forge frames); as src/sidecar/link.rs.
void checkOwner(const std::string& path, const struct stat& st)
{
    if (st.st_uid != geteuid())
    {
        throw ExchangeError
        (
            path + ": owned by user " + std::to_string(st.st_uid)
          + ", not by this user (" + std::to_string(geteuid())
          + "): another user could read or forge the exchange's frames; "
            "remove it or choose another exchange directory"
        );
    }
}

// mkdir -p (the parents of the exchange directory, as usual)
void makeDirs(const std::string& path)
{
    std::string part;
    for (std::size_t i = 0; i <= path.size(); ++i)
    {
        if (i == path.size() || (path[i] == '/' && i > 0))
        {
            part = path.substr(0, i);
            if (mkdir(part.c_str(), 0777) != 0 && errno != EEXIST)
            {
                throw ExchangeError
                (
                    "cannot create exchange directory " + part + ": "
                  + errnoText(errno)
                );
            }
        }
    }
}

// `path` as a directory only its owner can enter (0700). An existing one
// must be this user's and not writable by others; with `narrow` (a rank
// directory, fbi's own) it is made 0700, else left as it is.
void privateDir(const std::string& path, bool narrow)
{
    const std::size_t slash = path.find_last_of('/');
    if (slash != std::string::npos && slash > 0)
    {
        makeDirs(path.substr(0, slash));
    }
    if (mkdir(path.c_str(), 0700) == 0)
    {
        return;
    }
    if (errno != EEXIST)
    {
        throw ExchangeError
        (
            "cannot create exchange directory " + path + ": " + errnoText(errno)
        );
    }
    struct stat st;
    if (lstat(path.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    {
        throw ExchangeError(path + " exists and is not a directory");
    }
    checkOwner(path, st);
    const unsigned mode = st.st_mode & 07777;
    if (narrow && (mode & 077))
    {
        if (chmod(path.c_str(), 0700) != 0)
        {
            throw ExchangeError("cannot chmod 0700 " + path + ": " + errnoText(errno));
        }
    }
    else if (mode & 022)
    {
        char m[16];
        std::snprintf(m, sizeof m, "%o", mode);
        throw ExchangeError
        (
            path + ": writable by other users (mode " + m
          + "): choose an exchange directory of your own"
        );
    }
}

void makeFifo(const std::string& path)
{
    if (mkfifo(path.c_str(), 0600) != 0 && errno != EEXIST)
    {
        throw ExchangeError
        (
            "cannot create named pipe " + path + ": " + errnoText(errno)
        );
    }
    struct stat st;
    if (lstat(path.c_str(), &st) != 0 || !S_ISFIFO(st.st_mode))
    {
        throw ExchangeError
        (
            path + " exists but is not a named pipe; remove it or choose "
            "another exchange dir"
        );
    }
    checkOwner(path, st);
    if ((st.st_mode & 077) && chmod(path.c_str(), 0600) != 0)
    {
        throw ExchangeError("cannot chmod 0600 " + path + ": " + errnoText(errno));
    }
}

// Alive = signal 0 is deliverable and the process is not a zombie.
bool processAlive(int pid)
{
    if (pid <= 0)
    {
        return true;
    }
    if (kill(pid, 0) != 0 && errno == ESRCH)
    {
        return false;
    }
    char path[64];
    std::snprintf(path, sizeof path, "/proc/%d/stat", pid);
    FILE* f = std::fopen(path, "r");
    if (!f)
    {
        return true;
    }
    char buf[512];
    const std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
    std::fclose(f);
    buf[n] = 0;
    const char* rp = std::strrchr(buf, ')');
    if (rp && rp[1] == ' ' && (rp[2] == 'Z' || rp[2] == 'X'))
    {
        return false;
    }
    return true;
}

// The wire is little-endian, as the machines OpenFOAM runs on: values are
// copied as they are.
#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "fbiExchange assumes a little-endian machine"
#endif

template<class T>
void putLe(std::vector<char>& b, T v)
{
    const std::size_t at = b.size();
    b.resize(at + sizeof(T));
    std::memcpy(b.data() + at, &v, sizeof(T));
}

template<class T>
T getLe(const char* p)
{
    T v;
    std::memcpy(&v, p, sizeof(T));
    return v;
}

} // namespace


const char* kindName(std::uint16_t kind)
{
    switch (kind)
    {
        case kindHello: return "hello";
        case kindCellRequest: return "cell request";
        case kindVelocities: return "velocities";
        case kindSources: return "sources";
        case kindError: return "error";
        case kindGoodbye: return "goodbye";
        default: return "unknown";
    }
}


std::string hostName()
{
    char buf[256];
    if (gethostname(buf, sizeof buf) != 0)
    {
        return std::string();
    }
    buf[sizeof buf - 1] = 0;
    return std::string(buf);
}


Mode parseMode(const std::string& s)
{
    if (s == "pipe")
    {
        return Mode::pipe;
    }
    if (s == "file")
    {
        return Mode::file;
    }
    throw ExchangeError
    (
        "unknown exchange mode '" + s + "'; expected 'pipe' or 'file'"
    );
}


// * * * * * * * * * * * * * * * * Writer  * * * * * * * * * * * * * * * * //

Writer::Writer(std::uint16_t kind, std::size_t payloadHint)
{
    buf_.reserve(headerBytes + payloadHint);
    putLe(buf_, frameMagic);
    putLe(buf_, protocolVersion);
    putLe(buf_, kind);
    putLe(buf_, std::uint64_t(0));
}

void Writer::putU32(std::uint32_t v)
{
    putLe(buf_, v);
}

void Writer::putU64(std::uint64_t v)
{
    putLe(buf_, v);
}

void Writer::putF64(double v)
{
    putLe(buf_, v);
}

void Writer::putString(const std::string& s)
{
    putU32(std::uint32_t(s.size()));
    buf_.insert(buf_.end(), s.begin(), s.end());
}

const std::vector<char>& Writer::finish()
{
    const std::uint64_t len = buf_.size() - headerBytes;
    std::memcpy(buf_.data() + 8, &len, 8);
    return buf_;
}


// * * * * * * * * * * * * * * * * Reader  * * * * * * * * * * * * * * * * //

Reader::Reader(std::uint16_t kind, const std::vector<char>& payload)
:
    p_(payload.data()),
    end_(payload.data() + payload.size()),
    kind_(kind)
{}

void Reader::need(std::size_t n) const
{
    if (std::size_t(end_ - p_) < n)
    {
        throw ExchangeError
        (
            std::string("truncated ") + kindName(kind_) + " frame from the sidecar"
        );
    }
}

std::uint32_t Reader::getU32()
{
    need(4);
    const std::uint32_t v = getLe<std::uint32_t>(p_);
    p_ += 4;
    return v;
}

std::uint64_t Reader::getU64()
{
    need(8);
    const std::uint64_t v = getLe<std::uint64_t>(p_);
    p_ += 8;
    return v;
}

double Reader::getF64()
{
    need(8);
    const double v = getLe<double>(p_);
    p_ += 8;
    return v;
}

std::string Reader::getString()
{
    const std::uint32_t n = getU32();
    need(n);
    std::string s(p_, n);
    p_ += n;
    return s;
}

std::uint64_t Reader::getCount(std::size_t itemBytes)
{
    const std::uint64_t n = getU64();
    if (n > std::uint64_t(end_ - p_)/itemBytes)
    {
        throw ExchangeError
        (
            std::string("corrupt ") + kindName(kind_)
          + " frame from the sidecar: count exceeds the frame length"
        );
    }
    return n;
}

void Reader::expectEnd() const
{
    if (p_ != end_)
    {
        throw ExchangeError
        (
            std::string("corrupt ") + kindName(kind_)
          + " frame from the sidecar: trailing bytes"
        );
    }
}


// * * * * * * * * * * * * * * * * * Link  * * * * * * * * * * * * * * * * //

Link::Link(Mode mode, const std::string& dir, int rank, double timeout)
:
    mode_(mode),
    dir_(dir),
    rankDir_(dir + "/rank" + std::to_string(rank)),
    timeout_(timeout),
    rfd_(-1),
    wfd_(-1),
    seqOut_(0),
    seqIn_(0),
    inPos_(0),
    peerPid_(0),
    broken_(false)
{
    // A vanished reader must surface as EPIPE, not kill the solver.
    signal(SIGPIPE, SIG_IGN);
    privateDir(dir_, false);
    privateDir(rankDir_, true);

    if (mode_ == Mode::file)
    {
        // Leftovers of an earlier session: the sidecar writes nothing
        // before it has read this session's hello, so all of it is stale.
        DIR* d = opendir(rankDir_.c_str());
        if (!d)
        {
            throw ExchangeError("cannot list " + rankDir_ + ": " + errnoText(errno));
        }
        while (dirent* e = readdir(d))
        {
            const std::string n(e->d_name);
            if (n.compare(0, 4, "a2s.") == 0 || n.compare(0, 4, "s2a.") == 0)
            {
                unlink((rankDir_ + "/" + n).c_str());
            }
        }
        closedir(d);
        return;
    }

    const std::string a2s = rankDir_ + "/a2s.fifo";
    const std::string s2a = rankDir_ + "/s2a.fifo";
    makeFifo(a2s);
    makeFifo(s2a);

    // Our read end first (never blocks), so the sidecar can open its
    // write end as soon as it has read our hello.
    rfd_ = open(s2a.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (rfd_ < 0)
    {
        throw ExchangeError("cannot open " + s2a + ": " + errnoText(errno));
    }
    const double deadline = now() + timeout_;
    double pause = 1e-4;
    for (;;)
    {
        wfd_ = open(a2s.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
        if (wfd_ >= 0)
        {
            break;
        }
        if (errno != ENXIO)
        {
            throw ExchangeError("cannot open " + a2s + ": " + errnoText(errno));
        }
        if (now() > deadline)
        {
            throw ExchangeError
            (
                "no sidecar opened " + a2s + " within "
              + seconds(timeout_) + "; start the fbi sidecar "
                "(it must use the same exchange dir) or raise 'timeout'"
            );
        }
        sleepSeconds(pause);
        pause = std::min(2*pause, 1e-2);
    }
    // Large pipe buffers let a whole step's frame pass in one go.
    fcntl(wfd_, F_SETPIPE_SZ, 1 << 20);
}


Link::~Link()
{
    if (rfd_ >= 0)
    {
        close(rfd_);
    }
    if (wfd_ >= 0)
    {
        close(wfd_);
    }
}


std::string Link::describe() const
{
    return mode_ == Mode::pipe ? rankDir_ + "/s2a.fifo" : rankDir_;
}


void Link::checkPeer(const char* waitingFor) const
{
    if (!processAlive(peerPid_))
    {
        throw ExchangeError
        (
            "the sidecar process " + std::to_string(peerPid_)
          + " died while the adapter waited for " + waitingFor
          + " (" + describe() + ")"
        );
    }
}


void Link::readExact(char* dst, std::size_t n, double deadline, const char* what)
{
    std::size_t got = 0;
    while (got < n)
    {
        if (inPos_ < inBuf_.size())
        {
            const std::size_t k = std::min(n - got, inBuf_.size() - inPos_);
            std::memcpy(dst + got, inBuf_.data() + inPos_, k);
            inPos_ += k;
            got += k;
            continue;
        }
        inBuf_.clear();
        inPos_ = 0;

        const double left = deadline - now();
        if (left <= 0)
        {
            throw ExchangeError
            (
                "timed out after " + seconds(timeout_)
              + " waiting for " + what + " from the sidecar on "
              + describe() + "; raise 'timeout' if the sidecar is slow"
            );
        }
        pollfd p;
        p.fd = rfd_;
        p.events = POLLIN;
        p.revents = 0;
        const int slice = int(std::min(left, 0.1)*1000) + 1;
        const int r = poll(&p, 1, slice);
        if (r < 0)
        {
            if (errno == EINTR)
            {
                continue;
            }
            throw ExchangeError("poll on " + describe() + ": " + errnoText(errno));
        }
        if (r == 0)
        {
            checkPeer(what);
            continue;
        }
        if (p.revents & POLLIN)
        {
            inBuf_.resize(1 << 20);
            const ssize_t k = read(rfd_, inBuf_.data(), inBuf_.size());
            if (k > 0)
            {
                inBuf_.resize(std::size_t(k));
                continue;
            }
            inBuf_.clear();
            if (k < 0 && (errno == EAGAIN || errno == EINTR))
            {
                continue;
            }
            if (k < 0)
            {
                throw ExchangeError("read " + describe() + ": " + errnoText(errno));
            }
        }
        // POLLHUP without data, or read() == 0: every writer is gone.
        throw ExchangeError
        (
            std::string("the sidecar closed ") + describe() + " while the "
            "adapter waited for " + what + " (did the sidecar exit or crash?)"
        );
    }
}


void Link::writeAll(const char* src, std::size_t n, double deadline)
{
    std::size_t done = 0;
    while (done < n)
    {
        const ssize_t k = write(wfd_, src + done, n - done);
        if (k > 0)
        {
            done += std::size_t(k);
            continue;
        }
        if (k < 0 && errno == EPIPE)
        {
            throw ExchangeError
            (
                "the sidecar closed " + rankDir_ + "/a2s.fifo (did the "
                "sidecar exit or crash?)"
            );
        }
        if (k < 0 && errno != EAGAIN && errno != EINTR)
        {
            throw ExchangeError("write " + rankDir_ + "/a2s.fifo: " + errnoText(errno));
        }
        const double left = deadline - now();
        if (left <= 0)
        {
            throw ExchangeError
            (
                "timed out after " + seconds(timeout_) + " writing to "
              + rankDir_ + "/a2s.fifo: the sidecar does not read"
            );
        }
        pollfd p;
        p.fd = wfd_;
        p.events = POLLOUT;
        p.revents = 0;
        if (poll(&p, 1, int(std::min(left, 0.1)*1000) + 1) == 0)
        {
            checkPeer("the pipe to drain");
        }
    }
}


void Link::writeFile(const std::vector<char>& frame)
{
    char name[64];
    std::snprintf(name, sizeof name, "a2s.%08" PRIu64, seqOut_);
    const std::string path = rankDir_ + "/" + name;
    const std::string tmp = rankDir_ + "/." + name + ".tmp";
    // 0600: frames are for the peer only.
    unlink(tmp.c_str());
    const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    FILE* f = fd < 0 ? nullptr : fdopen(fd, "wb");
    if (!f)
    {
        if (fd >= 0)
        {
            close(fd);
        }
        throw ExchangeError("cannot write " + tmp + ": " + errnoText(errno));
    }
    const std::size_t k = std::fwrite(frame.data(), 1, frame.size(), f);
    if (std::fclose(f) != 0 || k != frame.size())
    {
        throw ExchangeError("cannot write " + tmp + ": " + errnoText(errno));
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
    {
        throw ExchangeError("cannot rename " + tmp + " to " + path + ": " + errnoText(errno));
    }
    ++seqOut_;
}


std::vector<char> Link::readFile(double deadline, const char* what)
{
    char name[64];
    std::snprintf(name, sizeof name, "s2a.%08" PRIu64, seqIn_);
    const std::string path = rankDir_ + "/" + name;
    const std::string taken = path + ".read";
    double pause = 2e-5;
    double lastCheck = now();
    for (;;)
    {
        // Claim the message by renaming it, then read it at leisure.
        if (std::rename(path.c_str(), taken.c_str()) == 0)
        {
            break;
        }
        if (errno != ENOENT)
        {
            throw ExchangeError("cannot claim " + path + ": " + errnoText(errno));
        }
        const double t = now();
        if (t > deadline)
        {
            throw ExchangeError
            (
                "timed out after " + seconds(timeout_)
              + " waiting for " + what + " from the sidecar (" + path
              + "); raise 'timeout' if the sidecar is slow"
            );
        }
        if (t - lastCheck > 0.05)
        {
            checkPeer(what);
            lastCheck = t;
        }
        sleepSeconds(pause);
        pause = std::min(2*pause, 1e-3);
    }
    struct stat st;
    if (lstat(taken.c_str(), &st) != 0)
    {
        throw ExchangeError("cannot read " + taken + ": " + errnoText(errno));
    }
    checkOwner(taken, st);
    FILE* f = std::fopen(taken.c_str(), "rb");
    if (!f)
    {
        throw ExchangeError("cannot read " + taken + ": " + errnoText(errno));
    }
    std::vector<char> data;
    char chunk[1 << 16];
    std::size_t k;
    while ((k = std::fread(chunk, 1, sizeof chunk, f)) > 0)
    {
        data.insert(data.end(), chunk, chunk + k);
    }
    std::fclose(f);
    unlink(taken.c_str());
    ++seqIn_;
    return data;
}


void Link::send(const std::vector<char>& frame)
{
    if (broken_)
    {
        throw ExchangeError("the exchange on " + rankDir_ + " failed earlier");
    }
    try
    {
        if (mode_ == Mode::pipe)
        {
            writeAll(frame.data(), frame.size(), now() + timeout_);
        }
        else
        {
            writeFile(frame);
        }
    }
    catch (...)
    {
        broken_ = true;
        throw;
    }
}


Frame Link::recv(const char* what)
{
    if (broken_)
    {
        throw ExchangeError("the exchange on " + rankDir_ + " failed earlier");
    }
    try
    {
        const double deadline = now() + timeout_;
        std::vector<char> file;
        const char* header;
        char head[headerBytes];
        if (mode_ == Mode::pipe)
        {
            readExact(head, headerBytes, deadline, what);
            header = head;
        }
        else
        {
            file = readFile(deadline, what);
            if (file.size() < headerBytes)
            {
                throw ExchangeError("truncated frame file in " + rankDir_);
            }
            header = file.data();
        }
        const std::uint32_t magic = getLe<std::uint32_t>(header);
        const std::uint16_t version = getLe<std::uint16_t>(header + 4);
        Frame f;
        f.kind = getLe<std::uint16_t>(header + 6);
        const std::uint64_t len = getLe<std::uint64_t>(header + 8);
        if (magic != frameMagic)
        {
            throw ExchangeError
            (
                "not an fbi exchange frame on " + describe() + " (bad magic)"
            );
        }
        if (version != protocolVersion)
        {
            throw ExchangeError
            (
                "protocol version mismatch on " + describe() + ": adapter "
                "speaks " + std::to_string(protocolVersion) + ", sidecar "
              + std::to_string(version) + "; rebuild the adapter "
                "(adapters/openfoam/install.sh) or the sidecar"
            );
        }
        if (len > maxPayloadBytes)
        {
            throw ExchangeError("corrupt frame length on " + describe());
        }
        if (mode_ == Mode::pipe)
        {
            f.payload.resize(std::size_t(len));
            readExact(f.payload.data(), f.payload.size(), deadline, what);
        }
        else
        {
            if (file.size() != headerBytes + len)
            {
                throw ExchangeError("frame file length mismatch in " + rankDir_);
            }
            f.payload.assign(file.begin() + headerBytes, file.end());
        }
        return f;
    }
    catch (...)
    {
        broken_ = true;
        throw;
    }
}

} // namespace fbi
