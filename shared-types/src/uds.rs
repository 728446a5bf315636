//! The same topics over Unix domain sockets: the obvious alternative to iceoryx2, with the same
//! structs, the same processes and the same serve loop, so the latency benchmark compares the
//! transports and nothing else.
//!
//! Every receiver listens on a `SOCK_SEQPACKET` socket `<root>/<prefix>uds/<topic>/<node>-<pid>`
//! (connection-oriented, message boundaries kept, buffered by bytes — a datagram socket would hold
//! only `net.unix.max_dgram_qlen` = 10 messages, far less than iceoryx2's 1024-sample buffers). The
//! topic's one sender holds the marker `<topic>/publisher` (its pid, so a second live sender is
//! refused and a dead one's marker is taken over), connects to every receiver's socket it finds,
//! and sends each message — the struct's bytes as they lie in memory — on every connection. It
//! looks for new receivers at most every [`SCAN_INTERVAL`] while it sends (and whenever it is asked
//! how many there are), so a receiver that appears meanwhile misses at most that much, as a late
//! iceoryx2 subscriber misses what came before it (history 0). A full receiver loses the message
//! (counted by [`UdsSender::dropped`]); a gone one is forgotten, its socket removed.
//!
//! A receiver's listening socket and connections sit in an epoll set of its own, whose descriptor
//! is what the serve loop waits on. Per message: one `send` per receiver; at the receiver, an
//! `epoll_wait` of its own set, the `recv` and the `recv` that finds the connection empty.

use core::cell::RefCell;
use core::marker::PhantomData;
use std::fs;
use std::io;
use std::os::fd::{AsRawFd, OwnedFd};
use std::os::unix::fs::{DirBuilderExt, FileTypeExt};
use std::path::{Path, PathBuf};
use std::time::Duration;

use iceoryx2::prelude::*;
use nix::sys::epoll::{Epoll, EpollCreateFlags, EpollEvent, EpollFlags, EpollTimeout};
use nix::sys::socket::{
    AddressFamily, Backlog, MsgFlags, SockFlag, SockType, UnixAddr, accept4, bind, connect, listen,
    recv, send, socket,
};

use crate::isolation::Isolation;
use crate::serve::{Attachment, Outlet, Publish, Source};
use crate::transport::{TOPICS, Topic, TransportError, Wire, now_ns};

/// How often a sender looks for new receivers while it sends.
pub const SCAN_INTERVAL: Duration = Duration::from_millis(20);

/// The marker a topic's sender holds.
const PUBLISHER: &str = "publisher";

/// A process's end of the Unix socket transport: where its sockets go, and its name in them.
#[derive(Debug, Clone)]
pub struct Uds {
    dir: PathBuf,
    node: String,
}

impl Uds {
    /// The transport of node `node` in `isolation`: its sockets go to [`Uds::dir`], made private
    /// (mode 0700) like the isolation's root.
    pub fn new(isolation: &Isolation, node: &str) -> Result<Self, TransportError> {
        isolation.validate()?;
        isolation.private_root()?;
        let dir = Self::dir(isolation);
        private_dir(&dir, "creating the socket folder")?;
        Ok(Self {
            dir,
            node: node.into(),
        })
    }

    /// The folder of an isolation's sockets: `<root>/<prefix>uds`.
    pub fn dir(isolation: &Isolation) -> PathBuf {
        Path::new(&isolation.root).join(format!("{}uds", isolation.prefix))
    }

    /// Removes what the transport made in `isolation` — the sockets and markers of the pipeline's
    /// topics, their folders and the socket folder — once its processes have ended; nothing else
    /// is touched, and a folder that holds anything else stays. Returns the files removed.
    pub fn remove(isolation: &Isolation) -> io::Result<usize> {
        let dir = Self::dir(isolation);
        let mut removed = 0;
        for topic in TOPICS {
            let folder = dir.join(topic);
            let entries = match fs::read_dir(&folder) {
                Ok(entries) => entries,
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
                Err(e) => return Err(e),
            };
            for entry in entries {
                let entry = entry?;
                if entry.file_type()?.is_socket() || entry.file_name() == PUBLISHER {
                    fs::remove_file(entry.path())?;
                    removed += 1;
                }
            }
            fs::remove_dir(&folder)?;
        }
        match fs::remove_dir(&dir) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => Err(e),
            _ => Ok(removed),
        }
    }

    fn topic_dir<T: Topic>(&self) -> Result<PathBuf, TransportError> {
        let folder = self.dir.join(T::NAME);
        private_dir(&folder, "creating the topic's socket folder")?;
        Ok(folder)
    }
}

impl Wire for Uds {
    type Receiver<T: Topic> = UdsReceiver<T>;
    type Sender<T: Topic> = UdsSender<T>;

    fn receiver<T: Topic>(&self) -> Result<UdsReceiver<T>, TransportError> {
        UdsReceiver::bind(self)
    }

    fn sender<T: Topic>(&self) -> Result<UdsSender<T>, TransportError> {
        UdsSender::open(self)
    }
}

/// Creates `dir` (and what leads to it) with mode 0700: no other user reaches the sockets.
fn private_dir(dir: &Path, what: &'static str) -> Result<(), TransportError> {
    fs::DirBuilder::new()
        .mode(0o700)
        .recursive(true)
        .create(dir)
        .map_err(|source| TransportError::Socket {
            what,
            path: dir.into(),
            source,
        })
}

fn seqpacket_socket(path: &Path) -> Result<OwnedFd, TransportError> {
    socket(
        AddressFamily::Unix,
        SockType::SeqPacket,
        SockFlag::SOCK_NONBLOCK | SockFlag::SOCK_CLOEXEC,
        None,
    )
    .map_err(|e| TransportError::Socket {
        what: "creating a socket for",
        path: path.into(),
        source: e.into(),
    })
}

fn address(path: &Path) -> Result<UnixAddr, TransportError> {
    UnixAddr::new(path).map_err(|e| TransportError::Socket {
        what: "a socket address (at most 107 bytes)",
        path: path.into(),
        source: e.into(),
    })
}

/// Whether process `pid` lives.
fn alive(pid: i32) -> bool {
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok()
}

/// The epoll key of a receiver's listening socket; connections are keyed from 1.
const LISTENING: u64 = 0;

/// The receiving end of a topic over Unix sockets.
pub struct UdsReceiver<T: Topic> {
    listener: OwnedFd,
    ready: Epoll,
    fd: FileDescriptor,
    connections: RefCell<Vec<(u64, OwnedFd)>>,
    next_key: core::cell::Cell<u64>,
    path: PathBuf,
    publisher: PathBuf,
    _topic: PhantomData<T>,
}

impl<T: Topic> core::fmt::Debug for UdsReceiver<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("UdsReceiver")
            .field("path", &self.path)
            .finish()
    }
}

impl<T: Topic> UdsReceiver<T> {
    fn bind(uds: &Uds) -> Result<Self, TransportError> {
        let folder = uds.topic_dir::<T>()?;
        let path = folder.join(format!("{}-{}", uds.node, std::process::id()));
        let fail = |what, e: nix::Error| TransportError::Socket {
            what,
            path: path.clone(),
            source: e.into(),
        };
        // A socket of an earlier process with this pid is stale.
        let _ = fs::remove_file(&path);
        let listener = seqpacket_socket(&path)?;
        bind(listener.as_raw_fd(), &address(&path)?).map_err(|e| fail("binding", e))?;
        listen(
            &listener,
            Backlog::new(16).map_err(|e| fail("listening on", e))?,
        )
        .map_err(|e| fail("listening on", e))?;
        let ready = Epoll::new(EpollCreateFlags::EPOLL_CLOEXEC).map_err(|e| fail("watching", e))?;
        ready
            .add(&listener, EpollEvent::new(EpollFlags::EPOLLIN, LISTENING))
            .map_err(|e| fail("watching", e))?;
        let fd = FileDescriptor::non_owning_new(ready.0.as_raw_fd())
            .ok_or_else(|| fail("watching", nix::Error::EBADF))?;
        Ok(Self {
            listener,
            ready,
            fd,
            connections: RefCell::new(Vec::new()),
            next_key: core::cell::Cell::new(LISTENING + 1),
            path,
            publisher: folder.join(PUBLISHER),
            _topic: PhantomData,
        })
    }

    fn fail(&self, what: &'static str, e: nix::Error) -> TransportError {
        TransportError::Socket {
            what,
            path: self.path.clone(),
            source: e.into(),
        }
    }

    /// Takes every waiting connection of a sender into the epoll set; returns their keys.
    fn accept(&self) -> Result<Vec<u64>, TransportError> {
        let mut accepted = Vec::new();
        loop {
            match accept4(
                &self.listener,
                SockFlag::SOCK_NONBLOCK | SockFlag::SOCK_CLOEXEC,
            ) {
                Ok(connection) => {
                    let key = self.next_key.get();
                    self.next_key.set(key + 1);
                    self.ready
                        .add(&connection, EpollEvent::new(EpollFlags::EPOLLIN, key))
                        .map_err(|e| self.fail("watching a connection of", e))?;
                    self.connections.borrow_mut().push((key, connection));
                    accepted.push(key);
                }
                Err(nix::Error::EAGAIN | nix::Error::ECONNABORTED | nix::Error::EINTR) => {
                    return Ok(accepted);
                }
                Err(e) => return Err(self.fail("accepting on", e)),
            }
        }
    }

    /// Reads every waiting message of connection `key` straight into a message; a record of
    /// another size is not one of this topic's and is skipped. Returns how many, and whether the
    /// sender hung up.
    fn read(&self, key: u64, each: &mut dyn FnMut(&T)) -> Result<(usize, bool), TransportError> {
        let connections = self.connections.borrow();
        let Some((_, connection)) = connections.iter().find(|(k, _)| *k == key) else {
            return Ok((0, false));
        };
        let mut count = 0;
        loop {
            let mut message = T::zeroed();
            match recv(
                connection.as_raw_fd(),
                bytemuck::bytes_of_mut(&mut message),
                MsgFlags::MSG_DONTWAIT | MsgFlags::MSG_TRUNC,
            ) {
                Ok(0) => return Ok((count, true)),
                Ok(n) if n == core::mem::size_of::<T>() => {
                    each(&message);
                    count += 1;
                }
                Ok(_) | Err(nix::Error::EINTR) => {}
                Err(nix::Error::EAGAIN) => return Ok((count, false)),
                Err(nix::Error::ECONNRESET) => return Ok((count, true)),
                Err(e) => return Err(self.fail("receiving on", e)),
            }
        }
    }
}

impl<T: Topic> UdsReceiver<T> {
    /// Reads connection `key`, and closes it when its sender hung up.
    fn take(&self, key: u64, each: &mut dyn FnMut(&T)) -> Result<usize, TransportError> {
        let (read, hung_up) = self.read(key, each)?;
        if hung_up {
            let mut connections = self.connections.borrow_mut();
            if let Some(i) = connections.iter().position(|(k, _)| *k == key) {
                let (_, connection) = connections.swap_remove(i);
                let _ = self.ready.delete(&connection);
            }
        }
        Ok(read)
    }
}

impl<T: Topic> Drop for UdsReceiver<T> {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

impl<T: Topic> FileDescriptorBased for UdsReceiver<T> {
    fn file_descriptor(&self) -> &FileDescriptor {
        &self.fd
    }
}

impl<T: Topic> SynchronousMultiplexing for UdsReceiver<T> {}

impl<T: Topic> Source<T> for UdsReceiver<T> {
    fn attachment(&self) -> &dyn Attachment {
        self
    }

    fn drain(&self, each: &mut dyn FnMut(&T)) -> Result<usize, TransportError> {
        let mut events = [EpollEvent::empty(); 4];
        let n = match self.ready.wait(&mut events, EpollTimeout::ZERO) {
            Ok(n) => n,
            Err(nix::Error::EINTR) => 0,
            Err(e) => return Err(self.fail("waiting on", e)),
        };
        let mut count = 0;
        for event in &events[..n] {
            if event.data() == LISTENING {
                // A new sender may have sent already: its connection is read at once.
                for key in self.accept()? {
                    count += self.take(key, each)?;
                }
            } else {
                count += self.take(event.data(), each)?;
            }
        }
        Ok(count)
    }

    fn senders(&self) -> usize {
        fs::read_to_string(&self.publisher)
            .ok()
            .and_then(|pid| pid.trim().parse().ok())
            .is_some_and(alive)
            .into()
    }
}

/// The receivers a sender has found.
#[derive(Debug, Default)]
struct Peers {
    sockets: Vec<(PathBuf, OwnedFd)>,
    scanned_ns: Option<u64>,
}

/// The publishing end of a topic over Unix sockets.
#[derive(Debug)]
pub struct UdsSender<T: Topic> {
    folder: PathBuf,
    marker: PathBuf,
    peers: RefCell<Peers>,
    dropped: u64,
    _topic: PhantomData<T>,
}

impl<T: Topic> UdsSender<T> {
    fn open(uds: &Uds) -> Result<Self, TransportError> {
        let folder = uds.topic_dir::<T>()?;
        let marker = folder.join(PUBLISHER);
        let io = |source| TransportError::Socket {
            what: "claiming the publisher marker",
            path: marker.clone(),
            source,
        };
        let mine = std::process::id().to_string();
        match fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&marker)
        {
            Ok(_) => {}
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                let other = fs::read_to_string(&marker).map_err(io)?;
                if let Ok(pid) = other.trim().parse::<i32>()
                    && alive(pid)
                    && pid != std::process::id() as i32
                {
                    return Err(TransportError::SocketPublisher {
                        service: T::SERVICE,
                        pid,
                    });
                }
            }
            Err(e) => return Err(io(e)),
        }
        fs::write(&marker, &mine).map_err(io)?;
        Ok(Self {
            folder,
            marker,
            peers: RefCell::new(Peers::default()),
            dropped: 0,
            _topic: PhantomData,
        })
    }

    /// Messages a full receiver could not take.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Connects to every receiver's socket not yet known; removes the sockets whose owner is gone.
    fn scan(&self, now: u64) {
        let mut peers = self.peers.borrow_mut();
        peers.scanned_ns = Some(now);
        let Ok(entries) = fs::read_dir(&self.folder) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let is_socket = entry.file_type().is_ok_and(|t| t.is_socket());
            if !is_socket || peers.sockets.iter().any(|(p, _)| *p == path) {
                continue;
            }
            let Ok(socket) = seqpacket_socket(&path) else {
                continue;
            };
            let Ok(addr) = address(&path) else {
                continue;
            };
            match connect(socket.as_raw_fd(), &addr) {
                Ok(()) => peers.sockets.push((path, socket)),
                Err(nix::Error::ECONNREFUSED) => {
                    let _ = fs::remove_file(&path);
                }
                Err(_) => {}
            }
        }
    }

    fn scan_if_due(&self, now: u64) {
        let due = self
            .peers
            .borrow()
            .scanned_ns
            .is_none_or(|t| now.saturating_sub(t) >= SCAN_INTERVAL.as_nanos() as u64);
        if due {
            self.scan(now);
        }
    }
}

impl<T: Topic> Drop for UdsSender<T> {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.marker);
    }
}

impl<T: Topic> Publish<T> for UdsSender<T> {
    /// Stamps the message's `t_sent_ns` and sends it to every receiver.
    fn publish(&mut self, mut message: T) -> Result<(), TransportError> {
        let now = now_ns();
        message.stamp_sent(now);
        self.scan_if_due(now);
        let bytes = bytemuck::bytes_of(&message);
        let peers = self.peers.get_mut();
        let mut dropped = 0;
        peers.sockets.retain(|(path, socket)| {
            match send(
                socket.as_raw_fd(),
                bytes,
                MsgFlags::MSG_DONTWAIT | MsgFlags::MSG_NOSIGNAL,
            ) {
                Ok(_) => true,
                Err(nix::Error::EAGAIN) => {
                    dropped += 1;
                    true
                }
                // The receiver is gone: forget it, and its socket.
                Err(_) => {
                    let _ = fs::remove_file(path);
                    false
                }
            }
        });
        self.dropped += dropped;
        Ok(())
    }
}

impl<T: Topic> Outlet<T> for UdsSender<T> {
    fn receivers(&self) -> usize {
        self.scan(now_ns());
        self.peers.borrow().sockets.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::RobotCommand;

    fn command(seq: u64) -> RobotCommand {
        let mut c: RobotCommand = bytemuck::Zeroable::zeroed();
        c.seq = seq;
        c.t_sensor_ns = 40 + seq;
        c
    }

    #[test]
    fn messages_arrive_whole_and_in_order_and_one_publisher_is_allowed() {
        let isolation = Isolation::private("udsorder");
        let claim = isolation.claim().unwrap();
        let uds = Uds::new(claim.isolation(), "test").unwrap();
        let rx: UdsReceiver<RobotCommand> = uds.receiver().unwrap();
        assert_eq!(rx.senders(), 0);
        let mut tx: UdsSender<RobotCommand> = uds.sender().unwrap();
        assert_eq!(rx.senders(), 1);
        assert_eq!(tx.receivers(), 1);
        // This process publishes already; a marker of another live process refuses a second.
        fs::write(&tx.marker, "1").unwrap();
        assert!(matches!(
            uds.sender::<RobotCommand>(),
            Err(TransportError::SocketPublisher { pid: 1, .. })
        ));
        for seq in 0..5 {
            tx.publish(command(seq)).unwrap();
        }
        let mut got = Vec::new();
        assert_eq!(rx.drain(&mut |c| got.push(*c)).unwrap(), 5);
        assert_eq!(
            got.iter().map(|c| c.seq).collect::<Vec<_>>(),
            [0, 1, 2, 3, 4]
        );
        assert_eq!(got[3].t_sensor_ns, 43);
        assert!(
            got.iter().all(|c| c.t_sent_ns > 0),
            "stamped on the way out"
        );
        assert_eq!(rx.drain(&mut |_| {}).unwrap(), 0);

        // A gone receiver is forgotten at the next send, its socket removed.
        let path = rx.path.clone();
        let stale = seqpacket_socket(&path).unwrap();
        drop(rx);
        bind(stale.as_raw_fd(), &address(&path).unwrap()).unwrap();
        drop(stale);
        tx.publish(command(9)).unwrap();
        assert_eq!(tx.receivers(), 0);
        assert!(!path.exists());
        drop(tx);
        assert_eq!(Uds::remove(claim.isolation()).unwrap(), 0);
        assert!(!Uds::dir(claim.isolation()).exists());
        claim.release().unwrap();
    }
}
