//! A TurtleBot3 Burger played on pseudo-terminals, so that the real `tb3` driver runs against
//! byte streams with no hardware.
//!
//! [`Tb3Emulator::start`] opens two pty pairs. The driver opens their slave sides
//! ([`Tb3Emulator::opencr_path`], [`Tb3Emulator::lidar_path`]) as it would `/dev/ttyACM0` and
//! the LiDAR's port; the emulator plays the other sides with three threads:
//!
//! - **OpenCR**: parses DYNAMIXEL Protocol 2.0 instructions for ID 200 and answers as the
//!   firmware's Dynamixel2Arduino slave does (PING, READ, WRITE; see [`firmware`]).
//! - **Physics**: in real time, every `physics_dt_s`, applies the firmware's command clamps,
//!   heartbeat watchdog and torque to the held command, steps a [`fleet_sim::sim::Simulator`]
//!   and integrates the wheel encoders from the motion.
//! - **LiDAR**: one revolution every `1 / world.lidar.rate_hz` seconds, ray cast by the
//!   simulator and encoded as the chosen model sends it, spread over the revolution.
//!
//! Notes for a host (the driver):
//! - Write a *changed* heartbeat (byte 19) before the first `cmd_vel` and at least every
//!   `heartbeat_timeout_ms`: the watchdog counts from boot, as the firmware's does.
//! - Answers and LiDAR bytes written while no host has the port open wait in the pty's queue
//!   until its buffer fills (then the emulator drops them); flush the input after opening.
//! - The emulator keeps each slave open itself, so a host may close and reopen its end.
//!
//! [`Faults`] injects a silent or noisy OpenCR, corrupted answers, and a noisy or corrupted
//! LiDAR stream, while running.

mod firmware;
mod lidar;
mod noise;
mod opencr;
mod physics;

use firmware::Core;
use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use serialport::{SerialPort, TTYPort};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tb3_hw::lidar::LidarModel;
use tb3_hw::table::{FIRMWARE_VERSION_CHECKED, MODEL_INFO_BURGER, MODEL_NUMBER_OPENCR};

/// How the emulated robot is built and behaves.
#[derive(Clone, Debug, PartialEq)]
pub struct EmulatorSettings {
    /// Which LiDAR is mounted (its protocol and baud rate).
    pub lidar: LidarModel,
    /// Seeds the simulated LiDAR's range noise (and the fault injectors' random bytes).
    pub seed: u64,
    /// Physics step, seconds of simulated and of wall time. Default 0.01.
    pub physics_dt_s: f64,
    /// The firmware's heartbeat watchdog: byte 19 unchanged this long zeroes the command.
    /// Default 500, the firmware's.
    pub heartbeat_timeout_ms: u64,
    /// How long a gyro calibration (a write of 1 to byte 59) reads back 1. Default 5000.
    pub calibration_ms: u64,
    /// Battery voltage reported (percentage follows, linear over 10.5..12.3 V). Default 12.0.
    pub battery_v: f64,
    /// Model number at address 0 and in PING answers. Default [`MODEL_NUMBER_OPENCR`].
    pub model_number: u16,
    /// Model information at address 2. Default [`MODEL_INFO_BURGER`].
    pub model_info: u32,
    /// Firmware version at address 6 and in PING answers. Default
    /// [`FIRMWARE_VERSION_CHECKED`].
    pub firmware_version: u8,
}

impl Default for EmulatorSettings {
    fn default() -> Self {
        Self {
            lidar: LidarModel::Lds01,
            seed: 1,
            physics_dt_s: 0.01,
            heartbeat_timeout_ms: 500,
            calibration_ms: 5000,
            battery_v: 12.0,
            model_number: MODEL_NUMBER_OPENCR,
            model_info: MODEL_INFO_BURGER,
            firmware_version: FIRMWARE_VERSION_CHECKED,
        }
    }
}

/// Why the emulator could not start.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// A pseudo-terminal pair could not be opened or set up.
    #[error("cannot open the {port} pseudo-terminal: {source}")]
    Pty {
        /// `"OpenCR"` or `"LiDAR"`.
        port: &'static str,
        #[source]
        source: serialport::Error,
    },
    /// The pseudo-terminal's slave has no path.
    #[error("the {port} pseudo-terminal has no device path")]
    PtyName {
        /// `"OpenCR"` or `"LiDAR"`.
        port: &'static str,
    },
    /// The robot index is not one of the world's robots.
    #[error("robot index {index} is not in the world ({robots} robots)")]
    RobotIndex {
        /// The index asked for.
        index: usize,
        /// How many robots the world has.
        robots: usize,
    },
    /// A setting (or a world setting the emulator needs) is out of range.
    #[error("bad setting {field}: {reason}")]
    BadSetting {
        /// The field, e.g. `physics_dt_s` or `world.lidar.rate_hz`.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A thread could not be started.
    #[error("cannot start the emulator's {thread} thread: {source}")]
    Thread {
        /// Which thread.
        thread: &'static str,
        #[source]
        source: std::io::Error,
    },
}

/// A snapshot of the emulated robot, for tests and for a user's console.
#[derive(Clone, Debug)]
pub struct EmulatorState {
    /// Simulated time, seconds since start.
    pub time_s: f64,
    /// The robot's true pose in the world.
    pub pose: proto::Pose2,
    /// Whether the robot has touched an obstacle or another robot (it stays stopped).
    pub collided: bool,
    /// Smallest clearance to anything so far, metres.
    pub min_clearance_m: f64,
    /// Distance driven, metres.
    pub path_length_m: f64,
    /// Byte 149.
    pub torque_enabled: bool,
    /// What the firmware drives now `(v, omega)`: the command registers x 0.01 (the host's
    /// truncation to 0.01 included), clamped to the firmware limits, zeroed by the watchdog,
    /// zero without torque, and with each wheel's goal velocity clamped to +-337 units.
    pub commanded_mps_radps: (f64, f64),
    /// The last physics step in which the robot moved.
    pub last_moving_at: Option<Instant>,
    /// Heartbeat writes that changed byte 19.
    pub heartbeat_changes: u64,
    /// Times the heartbeat watchdog zeroed a non-zero command.
    pub watchdog_stops: u64,
    /// Gyro calibrations started (writes of 1 to byte 59).
    pub calibrations: u64,
    /// Instructions answered, refusals included.
    pub instructions_answered: u64,
    /// Instructions answered with an error in the status packet's error byte.
    pub instructions_refused: u64,
    /// Bytes from the host that were in no packet (noise, cut or corrupted packets).
    pub bad_bytes_from_host: u64,
    /// Whether the LiDAR is streaming.
    pub lidar_running: bool,
    /// Whole revolutions written.
    pub lidar_revolutions_sent: u64,
    /// Start commands received (LDS-01, LDS-03).
    pub lidar_start_commands: u64,
    /// Stop commands received (LDS-01, LDS-03).
    pub lidar_stop_commands: u64,
    /// WRITE instructions that set at least one cmd_vel word.
    pub cmd_vel_writes: u64,
    /// The wheel positions the firmware reports, left and right, in ticks.
    pub wheel_ticks: [i32; 2],
    /// Answer bytes dropped because nobody read the OpenCR port.
    pub opencr_bytes_dropped: u64,
    /// LiDAR bytes dropped because nobody read the LiDAR port.
    pub lidar_bytes_dropped: u64,
}

/// Faults to inject while running; all off by default. Changes take effect at the next answer
/// or LiDAR packet.
#[derive(Debug, Default)]
pub struct Faults {
    opencr_silent: AtomicBool,
    opencr_noise_bytes: AtomicU32,
    opencr_corrupt_every: AtomicU32,
    lidar_noise_bytes: AtomicU32,
    lidar_corrupt_every: AtomicU32,
}

impl Faults {
    /// Stops answering (and carrying out) instructions, as a device that has died; `false`
    /// brings it back.
    pub fn set_opencr_silent(&self, silent: bool) {
        self.opencr_silent.store(silent, Ordering::Relaxed);
    }

    /// Writes this many random bytes before each answer.
    pub fn set_opencr_noise(&self, bytes_per_answer: u32) {
        self.opencr_noise_bytes
            .store(bytes_per_answer, Ordering::Relaxed);
    }

    /// Gives every `n`-th answer (counted from start) a wrong CRC; 0 never.
    pub fn set_opencr_corrupt_every(&self, n: u32) {
        self.opencr_corrupt_every.store(n, Ordering::Relaxed);
    }

    /// Inserts this many random bytes into each revolution's stream, between two packets.
    pub fn set_lidar_noise(&self, bytes_per_revolution: u32) {
        self.lidar_noise_bytes
            .store(bytes_per_revolution, Ordering::Relaxed);
    }

    /// Flips (inverts) the middle byte of every `n`-th LiDAR packet (counted from start); 0
    /// never. The LDS-02 CRC and the LDS-03 checksum catch it; the LDS-01's checksum is
    /// unchecked, so there it garbles a reading.
    pub fn set_lidar_corrupt_every(&self, n: u32) {
        self.lidar_corrupt_every.store(n, Ordering::Relaxed);
    }

    pub(crate) fn opencr_silent(&self) -> bool {
        self.opencr_silent.load(Ordering::Relaxed)
    }

    pub(crate) fn opencr_noise_bytes(&self) -> u32 {
        self.opencr_noise_bytes.load(Ordering::Relaxed)
    }

    pub(crate) fn opencr_corrupt_every(&self) -> u32 {
        self.opencr_corrupt_every.load(Ordering::Relaxed)
    }

    pub(crate) fn lidar_noise_bytes(&self) -> u32 {
        self.lidar_noise_bytes.load(Ordering::Relaxed)
    }

    pub(crate) fn lidar_corrupt_every(&self) -> u32 {
        self.lidar_corrupt_every.load(Ordering::Relaxed)
    }
}

/// What the threads share.
#[derive(Debug)]
pub(crate) struct Shared {
    core: Mutex<Core>,
    pub(crate) faults: Faults,
    stop: AtomicBool,
}

impl Shared {
    /// The core, even if a thread panicked while holding it (the state is still usable for a
    /// snapshot, and the emulator must still stop).
    pub(crate) fn core(&self) -> MutexGuard<'_, Core> {
        self.core
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    pub(crate) fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// The longest any thread waits before looking at the stop flag.
pub(crate) const POLL_INTERVAL: Duration = Duration::from_millis(10);

/// An emulated TurtleBot3 Burger on two pseudo-terminals. Stops its threads on
/// [`Tb3Emulator::stop`] or when dropped.
#[derive(Debug)]
pub struct Tb3Emulator {
    opencr_path: PathBuf,
    lidar_path: PathBuf,
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    /// The slave sides, held open (never read) so that a host closing its end does not leave
    /// the master without a slave (reads would fail with EIO, and the queue would be lost).
    _opencr_slave: TTYPort,
    _lidar_slave: TTYPort,
}

/// Checks the settings and the world values the emulator relies on.
fn validate(
    world: &World,
    robot_index: usize,
    settings: &EmulatorSettings,
) -> Result<(), EmulatorError> {
    let bad =
        |field: &'static str, reason: String| Err(EmulatorError::BadSetting { field, reason });
    if robot_index >= world.robots.len() {
        return Err(EmulatorError::RobotIndex {
            index: robot_index,
            robots: world.robots.len(),
        });
    }
    let dt = settings.physics_dt_s;
    if !(dt.is_finite() && dt > 0.0 && dt <= 0.5) {
        return bad("physics_dt_s", format!("{dt} is not in (0, 0.5] seconds"));
    }
    if settings.heartbeat_timeout_ms == 0 {
        return bad("heartbeat_timeout_ms", "must be positive".to_owned());
    }
    let battery_v = settings.battery_v;
    if !(battery_v.is_finite() && battery_v >= 0.0) {
        return bad("battery_v", format!("{battery_v} is not a voltage"));
    }
    let rate_hz = world.lidar.rate_hz;
    if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100.0) {
        return bad(
            "world.lidar.rate_hz",
            format!("{rate_hz} is not in (0, 100] Hz"),
        );
    }
    if world.lidar.beams == 0 {
        return bad("world.lidar.beams", "must be positive".to_owned());
    }
    Ok(())
}

/// Opens a pty pair: (master reader, master writer, kept slave, slave path).
fn open_pty(port: &'static str) -> Result<(TTYPort, TTYPort, TTYPort, PathBuf), EmulatorError> {
    let pty = |source| EmulatorError::Pty { port, source };
    let (master, slave) = TTYPort::pair().map_err(pty)?;
    let path = slave
        .name()
        .map(PathBuf::from)
        .ok_or(EmulatorError::PtyName { port })?;
    let mut writer = master.try_clone_native().map_err(pty)?;
    let mut reader = master;
    // Reads wake up often to see the stop flag; writes give up quickly when nobody reads.
    reader.set_timeout(POLL_INTERVAL).map_err(pty)?;
    writer.set_timeout(Duration::from_millis(20)).map_err(pty)?;
    Ok((reader, writer, slave, path))
}

impl Tb3Emulator {
    /// Opens two pty pairs and starts the threads; robot `robot_index` of `world` starts at
    /// its start pose.
    pub fn start(
        world: World,
        robot_index: usize,
        settings: EmulatorSettings,
    ) -> Result<Self, EmulatorError> {
        validate(&world, robot_index, &settings)?;
        let (opencr_reader, opencr_writer, opencr_slave, opencr_path) = open_pty("OpenCR")?;
        let (lidar_reader, lidar_writer, lidar_slave, lidar_path) = open_pty("LiDAR")?;
        let rate_hz = world.lidar.rate_hz;
        let sim = Simulator::new(world, settings.seed, settings.physics_dt_s);
        let physics_dt = Duration::from_secs_f64(settings.physics_dt_s);
        let model = settings.lidar;
        let seed = settings.seed;
        let shared = Arc::new(Shared {
            core: Mutex::new(Core::new(sim, robot_index, settings)),
            faults: Faults::default(),
            stop: AtomicBool::new(false),
        });
        let mut emulator = Self {
            opencr_path,
            lidar_path,
            shared,
            threads: Vec::new(),
            _opencr_slave: opencr_slave,
            _lidar_slave: lidar_slave,
        };
        // On an error below, dropping `emulator` stops the threads already started.
        let spawn = |name: &'static str, body: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new()
                .name(format!("tb3-emu-{name}"))
                .spawn(body)
                .map_err(|source| EmulatorError::Thread {
                    thread: name,
                    source,
                })
        };
        let shared = Arc::clone(&emulator.shared);
        emulator.threads.push(spawn(
            "physics",
            Box::new(move || physics::run(&shared, physics_dt)),
        )?);
        let shared = Arc::clone(&emulator.shared);
        emulator.threads.push(spawn(
            "opencr",
            Box::new(move || opencr::run(&shared, opencr_reader, opencr_writer, seed)),
        )?);
        let shared = Arc::clone(&emulator.shared);
        let lidar = lidar::LidarStream::new(model, rate_hz, seed);
        emulator.threads.push(spawn(
            "lidar",
            Box::new(move || lidar.run(&shared, lidar_reader, lidar_writer)),
        )?);
        tracing::debug!(
            opencr = %emulator.opencr_path.display(),
            lidar = %emulator.lidar_path.display(),
            "tb3 emulator started"
        );
        Ok(emulator)
    }

    /// The pty slave the driver opens as the OpenCR board.
    pub fn opencr_path(&self) -> &Path {
        &self.opencr_path
    }

    /// The pty slave the driver opens as the LiDAR.
    pub fn lidar_path(&self) -> &Path {
        &self.lidar_path
    }

    /// A snapshot of the robot and the counters.
    pub fn state(&self) -> EmulatorState {
        self.shared.core().state()
    }

    /// The fault injectors; they may be changed while running.
    pub fn faults(&self) -> &Faults {
        &self.shared.faults
    }

    /// Stops and joins the threads; the final state.
    pub fn stop(mut self) -> EmulatorState {
        self.shutdown();
        self.state()
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            if thread.join().is_err() {
                tracing::warn!("tb3 emulator: a thread panicked");
            }
        }
    }
}

impl Drop for Tb3Emulator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Writes `bytes`, giving up at the port's write timeout when nobody reads; the number of
/// bytes dropped.
pub(crate) fn write_or_drop(port: &mut TTYPort, bytes: &[u8]) -> u64 {
    use std::io::{ErrorKind, Write};
    let mut sent = 0;
    while sent < bytes.len() {
        match port.write(&bytes[sent..]) {
            Ok(0) => break,
            Ok(n) => sent += n,
            Err(error) if error.kind() == ErrorKind::Interrupted => {}
            Err(error) => {
                tracing::trace!(%error, "tb3 emulator: write dropped");
                break;
            }
        }
    }
    (bytes.len() - sent) as u64
}
