//! [`Tb3Driver`]: the agent's driver for a bare TurtleBot3. One thread owns the OpenCR port
//! (a sensor read every 50 ms, the heartbeat, the commands), one the LiDAR's; the agent's loop
//! only trades with them through shared slots, so a slow serial answer never stalls it.

use super::lidar::LidarStream;
use super::opencr::{self, DxlClient, LinkStats, OpencrError};
use super::Tb3Settings;
use crate::agent::{Driver, DriverError, OdomReading};
use crate::base::{BaseSettings, CmdVelSchedule, FreshOdometry, VelocityLimits};
use fleet_glue::lock_unpoisoned;
use proto::{LaserScan, Pose2};
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tb3_hw::odometry::Odometry;
use tb3_hw::table::{self, DeviceInfo, Sensors};

/// Why the driver could not start.
#[derive(Debug, thiserror::Error)]
pub enum Tb3Error {
    #[error("{role} at {path}: {source}{hint}")]
    Open {
        role: &'static str,
        path: String,
        #[source]
        source: serialport::Error,
        hint: &'static str,
    },
    #[error(transparent)]
    Opencr(#[from] OpencrError),
    #[error("the LiDAR at {path}: {source}")]
    Lidar {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("starting the {0} thread: {1}")]
    Thread(&'static str, std::io::Error),
    /// The driver's odometry is the Burger's (its wheel radius and separation): a Waffle's
    /// pose would turn at 0.160/0.287 of the true rate.
    #[error("[base] model = \"{0}\": the tb3 driver computes the Burger's odometry only; drive a {0} with --driver ros2 (turtlebot3_node knows its wheels)")]
    NotBurger(crate::base::RobotModel),
}

/// What the driver has seen, cumulative; the exit summary's `tb3` object.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Tb3Stats {
    /// The board's identity as read at start.
    pub model_number: u16,
    pub model_info: u32,
    pub firmware_version: u8,
    /// The last sensor read's battery voltage, V, and device status (0 running, -1 motors
    /// missing).
    pub battery_v: f64,
    pub device_status: i8,
    pub sensor_reads: u64,
    pub heartbeats: u64,
    pub cmd_vel_writes: u64,
    /// Times the agent's loop went silent for `agent_silence_ms` and the driver stopped the
    /// robot and the heartbeat.
    pub agent_silences: u64,
    /// Times the board was found holding a zero where a motion was written (its watchdog
    /// fired) and the command was written again.
    pub commands_rewritten: u64,
    /// The OpenCR link: answers, retries, timeouts, device errors, bytes skipped.
    pub opencr: LinkStats,
    /// The LiDAR stream.
    pub lidar: tb3_hw::lidar::DecoderStats,
    /// Revolutions held back because odometry was not fresh.
    pub scans_without_odometry: u64,
    /// The last thing that went wrong, for the summary.
    pub last_problem: Option<String>,
}

/// What the agent wants of the board, and when its loop last ran.
#[derive(Debug)]
struct Wanted {
    v_mps: f64,
    omega_radps: f64,
    /// Bumped for every command the schedule sends again unchanged (a repeated stop).
    repeat: u64,
    /// When the agent's loop last ran; None until it first does (the driver is opened before
    /// the agent's session, which may take a while).
    fed_at: Option<Instant>,
}

#[derive(Debug, Default)]
struct Inbox {
    /// The newest revolution, and why it should not be trusted if it should not.
    scan: Option<(LaserScan, Option<String>)>,
    odom: Option<OdomReading>,
    /// Set by a device thread that had to give up: the driver's next `advance` fails with it.
    failure: Option<String>,
}

#[derive(Debug)]
struct Shared {
    wanted: Mutex<Wanted>,
    wake: Condvar,
    inbox: Mutex<Inbox>,
    stats: Arc<Mutex<Tb3Stats>>,
    stop: AtomicBool,
    /// The last problem logged, and when.
    logged: Mutex<Option<(String, Instant)>>,
}

impl Shared {
    /// Notes a problem for the summary; logs it unless it repeats the last one within a
    /// second (a board that refuses every write would otherwise flood the log).
    fn problem(&self, problem: String) {
        let mut logged = lock_unpoisoned(&self.logged);
        let now = Instant::now();
        let repeat = logged.as_ref().is_some_and(|(last, at)| {
            *last == problem && now.duration_since(*at) < Duration::from_secs(1)
        });
        if !repeat {
            tracing::warn!(%problem, "tb3");
            *logged = Some((problem.clone(), now));
        }
        lock_unpoisoned(&self.stats).last_problem = Some(problem);
    }
}

/// The driver. Dropping it stops both threads: the board gets a zero command (and torque
/// off, when set), the LiDAR its stop command.
pub struct Tb3Driver {
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    scan_ready: Arc<tokio::sync::Notify>,
    schedule: CmdVelSchedule,
    limits: VelocityLimits,
    odom: FreshOdometry,
    /// Why the revolution `advance` returned last is not to be trusted, if it is not.
    lidar_fault: Option<String>,
}

impl std::fmt::Debug for Tb3Driver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tb3Driver")
            .field("odom", &self.odom.reading())
            .finish_non_exhaustive()
    }
}

fn open_port(
    role: &'static str,
    path: &str,
    baud: u32,
    timeout: Duration,
) -> Result<TTYPort, Tb3Error> {
    serialport::new(path, baud)
        .timeout(timeout)
        .open_native()
        .map_err(|source| {
            let hint = match source.kind() {
                serialport::ErrorKind::NoDevice => {
                    ": is it plugged in and is this its name (ls -l /dev/serial/by-id/), and is no other program (turtlebot3_node, a LiDAR driver) holding it?"
                }
                serialport::ErrorKind::Io(std::io::ErrorKind::PermissionDenied) => {
                    ": no permission; add the user to the dialout group (sudo usermod -aG dialout $USER, then log in again)"
                }
                serialport::ErrorKind::Io(std::io::ErrorKind::NotFound) => {
                    ": no such device; is it plugged in (ls -l /dev/ttyACM* /dev/ttyUSB*)?"
                }
                _ => "",
            };
            Tb3Error::Open {
                role,
                path: path.to_owned(),
                source,
                hint,
            }
        })
}

/// How long a board that is still booting (it resets when its USB port opens) gets to answer.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// After a failed command write, the next try waits this long.
const RETRY_PAUSE: Duration = Duration::from_millis(20);
/// How long one LiDAR read blocks: the stop flag is seen at least this often.
const LIDAR_READ_TIMEOUT: Duration = Duration::from_millis(20);

impl Tb3Driver {
    /// Opens the board and the LiDAR, checks the board, switches torque on and calibrates the
    /// gyro (blocking for `gyro_calibration_s`), and starts the device threads.
    pub fn open(
        settings: &Tb3Settings,
        base: &BaseSettings,
        stats: Arc<Mutex<Tb3Stats>>,
    ) -> Result<Self, Tb3Error> {
        if base.model != crate::base::RobotModel::Burger {
            return Err(Tb3Error::NotBurger(base.model));
        }
        let port = open_port(
            "the OpenCR",
            &settings.opencr,
            settings.opencr_baud,
            Duration::from_millis(settings.response_timeout_ms),
        )?;
        let _ = port.clear(serialport::ClearBuffer::All);
        let mut client = DxlClient::new(
            port,
            settings.opencr.clone(),
            table::OPENCR_ID,
            Duration::from_millis(settings.response_timeout_ms),
            settings.retries,
        );
        let info = opencr::identify(&mut client, settings, CONNECT_TIMEOUT)?;
        tracing::info!(port = %settings.opencr, model = info.model_number, model_info = info.model_info,
            firmware = info.firmware_version, "OpenCR found");
        opencr::prepare(&mut client, settings)?;
        record_identity(&stats, &info);

        let lidar_port = open_port(
            "the LiDAR",
            &settings.lidar,
            settings.lidar_baud_rate(),
            LIDAR_READ_TIMEOUT,
        )?;
        let lidar = LidarStream::start(lidar_port, settings.lidar_model, base.mount()).map_err(
            |source| Tb3Error::Lidar {
                path: settings.lidar.clone(),
                source,
            },
        )?;
        Self::start(client, lidar, settings, base, stats)
    }

    /// The driver over links already open and prepared (the board identified, torque on).
    pub fn start<P, L>(
        client: DxlClient<P>,
        lidar: LidarStream<L>,
        settings: &Tb3Settings,
        base: &BaseSettings,
        stats: Arc<Mutex<Tb3Stats>>,
    ) -> Result<Self, Tb3Error>
    where
        P: Read + Write + Send + 'static,
        L: Read + Write + Send + 'static,
    {
        let shared = Arc::new(Shared {
            wanted: Mutex::new(Wanted {
                v_mps: 0.0,
                omega_radps: 0.0,
                repeat: 0,
                fed_at: None,
            }),
            wake: Condvar::new(),
            inbox: Mutex::new(Inbox::default()),
            stats,
            stop: AtomicBool::new(false),
            logged: Mutex::new(None),
        });
        let scan_ready = Arc::new(tokio::sync::Notify::new());
        let mut driver = Self {
            shared: shared.clone(),
            threads: Vec::new(),
            scan_ready: scan_ready.clone(),
            schedule: base.schedule(),
            limits: base.limits(),
            odom: base.fresh_odometry(),
            lidar_fault: None,
        };
        let board = BoardLoop {
            client,
            shared: shared.clone(),
            settings: settings.clone(),
            world_from_odom: base.world_from_odom(),
        };
        // Each thread is pushed as soon as it runs: if the second fails to start, dropping the
        // driver still stops the first.
        driver.threads.push(
            std::thread::Builder::new()
                .name("tb3-opencr".into())
                .spawn(move || {
                    let shared = board.shared.clone();
                    let run = std::panic::AssertUnwindSafe(|| board.run());
                    if std::panic::catch_unwind(run).is_err() {
                        // The heartbeat died with the thread: the firmware stops the wheels.
                        lock_unpoisoned(&shared.inbox).failure =
                            Some("the OpenCR thread panicked; the firmware stops the wheels 500 ms after the last heartbeat".into());
                    }
                })
                .map_err(|e| Tb3Error::Thread("OpenCR", e))?,
        );
        let lidar_timeout = Duration::from_millis(settings.lidar_timeout_ms);
        driver.threads.push(
            std::thread::Builder::new()
                .name("tb3-lidar".into())
                .spawn(move || {
                    let run = std::panic::AssertUnwindSafe(|| {
                        lidar_loop(lidar, &shared, &scan_ready, lidar_timeout)
                    });
                    if std::panic::catch_unwind(run).is_err() {
                        lock_unpoisoned(&shared.inbox).failure =
                            Some("the LiDAR thread panicked".into());
                    }
                })
                .map_err(|e| Tb3Error::Thread("LiDAR", e))?,
        );
        Ok(driver)
    }

    fn want(&mut self, v_mps: f64, omega_radps: f64, now_ns: u64, force: bool) {
        let send = self.schedule.offer(v_mps, omega_radps, now_ns) || force;
        let mut w = lock_unpoisoned(&self.shared.wanted);
        w.fed_at = Some(Instant::now());
        let changed = (w.v_mps, w.omega_radps) != (v_mps, omega_radps);
        if changed || send {
            w.v_mps = v_mps;
            w.omega_radps = omega_radps;
            if send && !changed {
                w.repeat += 1;
            }
            self.shared.wake.notify_all();
        }
    }
}

fn record_identity(stats: &Mutex<Tb3Stats>, info: &DeviceInfo) {
    let mut s = lock_unpoisoned(stats);
    s.model_number = info.model_number;
    s.model_info = info.model_info;
    s.firmware_version = info.firmware_version;
}

impl Drop for Tb3Driver {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        {
            let mut w = lock_unpoisoned(&self.shared.wanted);
            w.v_mps = 0.0;
            w.omega_radps = 0.0;
        }
        self.shared.wake.notify_all();
        for t in self.threads.drain(..) {
            if t.join().is_err() {
                tracing::error!("a tb3 device thread panicked");
            }
        }
    }
}

impl Driver for Tb3Driver {
    fn advance(&mut self, now_ns: u64) -> Result<Option<LaserScan>, DriverError> {
        lock_unpoisoned(&self.shared.wanted).fed_at = Some(Instant::now());
        let (scan, odom, failure) = {
            let mut inbox = lock_unpoisoned(&self.shared.inbox);
            (inbox.scan.take(), inbox.odom.take(), inbox.failure.take())
        };
        if let Some(failure) = failure {
            return Err(DriverError::Failed(failure));
        }
        if let Some(odom) = odom {
            self.odom.update(odom, now_ns);
        }
        let Some((scan, fault)) = scan else {
            return Ok(None);
        };
        self.lidar_fault = fault;
        let admitted = self.odom.admit(scan, now_ns);
        if admitted.is_none() {
            let mut st = lock_unpoisoned(&self.shared.stats);
            st.scans_without_odometry += 1;
            st.last_problem = Some("scan held back: no fresh odometry".into());
        }
        Ok(admitted)
    }

    fn odometry(&self) -> OdomReading {
        self.odom.reading()
    }

    fn set_velocity(
        &mut self,
        v_mps: f64,
        omega_radps: f64,
        now_ns: u64,
    ) -> Result<(), DriverError> {
        let (v, omega) = self.limits.clamp(v_mps, omega_radps);
        self.want(v, omega, now_ns, false);
        Ok(())
    }

    fn stop(&mut self, now_ns: u64) -> Result<(), DriverError> {
        self.want(0.0, 0.0, now_ns, true);
        Ok(())
    }

    fn scan_ready(&self) -> Option<Arc<tokio::sync::Notify>> {
        Some(self.scan_ready.clone())
    }

    fn lidar_fault(&self) -> Option<String> {
        self.lidar_fault.clone()
    }

    fn base_report(&self) -> Option<proto::msg::BaseReport> {
        let st = lock_unpoisoned(&self.shared.stats);
        (st.sensor_reads > 0).then_some(proto::msg::BaseReport {
            battery_v: st.battery_v as f32,
            status: st.device_status,
        })
    }
}

/// The OpenCR thread: everything that goes over the board's port.
struct BoardLoop<P> {
    client: DxlClient<P>,
    shared: Arc<Shared>,
    settings: Tb3Settings,
    world_from_odom: Pose2,
}

impl<P: Read + Write> BoardLoop<P> {
    fn run(mut self) {
        let start = Instant::now();
        let read_period = Duration::from_millis(self.settings.read_period_ms);
        let heartbeat_period = Duration::from_millis(self.settings.heartbeat_period_ms);
        let silence = Duration::from_millis(self.settings.agent_silence_ms);
        let device_timeout = Duration::from_millis(self.settings.device_timeout_ms);
        let mut odometry = Odometry::new();
        let mut next_read = start;
        let mut next_heartbeat = start;
        let mut heartbeat: u8 = 0;
        // What the board was last told: (v, omega, repeat). None: nothing yet, or to be
        // written again.
        let mut written: Option<(f64, f64, u64)> = None;
        let mut silent = false;
        let mut last_answer = start;
        let mut last_heartbeat_ok = start;
        // A failed command write is tried again from then on, not at once (no spin).
        let mut retry_at = start;
        // Since when a zero has been wanted but not acknowledged.
        let mut zero_unconfirmed_since: Option<Instant> = None;
        while !self.shared.stop.load(Ordering::SeqCst) {
            let now = Instant::now();
            let (v, omega, repeat, fed, alive) = {
                let mut w = lock_unpoisoned(&self.shared.wanted);
                let alive = w
                    .fed_at
                    .is_some_and(|t| now.saturating_duration_since(t) <= silence);
                if !alive {
                    // What a silent agent last asked for is void: when it comes back, the
                    // board drives only what it asks for from then on, never a stale motion.
                    w.v_mps = 0.0;
                    w.omega_radps = 0.0;
                }
                (w.v_mps, w.omega_radps, w.repeat, w.fed_at.is_some(), alive)
            };
            if fed && alive == silent {
                silent = !alive;
                if silent {
                    lock_unpoisoned(&self.shared.stats).agent_silences += 1;
                    self.shared.problem(format!(
                        "the agent's loop has not run for {} ms: robot stopped, heartbeat held",
                        self.settings.agent_silence_ms
                    ));
                }
            }
            let target = (v, omega, repeat);
            let wants_zero = (v, omega) == (0.0, 0.0);
            // The heartbeat goes first: a firmware whose heartbeat went stale zeroes any
            // command it is given, so an agent coming back (or starting) must refresh it
            // before its command can drive. It is held while the agent is silent, and while
            // a zero the agent wants has gone unacknowledged for a heartbeat period: the
            // firmware's watchdog then stops the wheels in its place.
            let zero_stuck = zero_unconfirmed_since
                .is_some_and(|t| now.saturating_duration_since(t) >= heartbeat_period);
            if alive && !zero_stuck && now >= next_heartbeat {
                heartbeat = heartbeat.wrapping_add(1);
                if self.ask(&table::heartbeat_write(heartbeat), &mut last_answer) {
                    lock_unpoisoned(&self.shared.stats).heartbeats += 1;
                    // After a lapse long enough for the firmware's watchdog to have zeroed
                    // its command (a stall of this machine, lost heartbeats), write the
                    // command again: the firmware does not restore it.
                    if now.saturating_duration_since(last_heartbeat_ok)
                        >= Duration::from_millis(super::FIRMWARE_HEARTBEAT_TIMEOUT_MS)
                        && written.is_some_and(|(wv, wo, _)| (wv, wo) != (0.0, 0.0))
                    {
                        lock_unpoisoned(&self.shared.stats).commands_rewritten += 1;
                        written = None;
                    }
                    last_heartbeat_ok = now;
                }
                next_heartbeat = later(next_heartbeat, heartbeat_period, now);
            }
            let due = match written {
                None => true,
                Some((wv, wo, wr)) => (wv, wo) != (v, omega) || (alive && wr != repeat),
            };
            if due && now >= retry_at {
                if self.ask(&table::cmd_vel_write(v, omega), &mut last_answer) {
                    written = Some(target);
                    lock_unpoisoned(&self.shared.stats).cmd_vel_writes += 1;
                } else {
                    retry_at = now + RETRY_PAUSE;
                }
            }
            let zero_acknowledged =
                wants_zero && written.is_some_and(|(wv, wo, _)| (wv, wo) == (0.0, 0.0));
            zero_unconfirmed_since =
                match (wants_zero && !zero_acknowledged, zero_unconfirmed_since) {
                    (false, _) => None,
                    (true, None) => Some(now),
                    (true, since) => since,
                };
            if now >= next_read {
                let echo = self.read_sensors(&mut odometry, start, &mut last_answer);
                next_read = later(next_read, read_period, now);
                // The board drives something while a zero was written (that write's answer
                // was taken from a late one, or the board lost it): write the zero again.
                let wrote_zero = written.is_some_and(|(wv, wo, _)| (wv, wo) == (0.0, 0.0));
                if let Some(echo) = echo.filter(|_| wrote_zero) {
                    if echo != [0; 6] {
                        lock_unpoisoned(&self.shared.stats).commands_rewritten += 1;
                        self.shared.problem(
                            "the OpenCR held a motion where a zero was written: written again"
                                .into(),
                        );
                        written = None;
                    }
                }
            }
            if last_answer.elapsed() > device_timeout {
                let failure = format!(
                    "the OpenCR on {} stopped answering: nothing for {} ms (device_timeout_ms); the firmware stops the wheels 500 ms after the last heartbeat it heard. Check the USB cable and the board's power",
                    self.client.port_name(),
                    last_answer.elapsed().as_millis()
                );
                self.shared.problem(failure.clone());
                lock_unpoisoned(&self.shared.inbox).failure = Some(failure);
                break;
            }
            let mut until = if alive {
                next_read.min(next_heartbeat)
            } else {
                next_read
            };
            if silent {
                // Look again soon for the agent's return.
                until = until.min(Instant::now() + Duration::from_millis(10));
            }
            if due {
                until = until.min(retry_at.max(Instant::now() + Duration::from_millis(1)));
            }
            let w = lock_unpoisoned(&self.shared.wanted);
            if self.shared.stop.load(Ordering::SeqCst) {
                break;
            }
            let changed = (w.v_mps, w.omega_radps, w.repeat)
                != written.map_or((f64::NAN, f64::NAN, 0), |x| x);
            // A new wish is served at once, unless the last write just failed.
            if !changed || silent || Instant::now() < retry_at {
                let wait = until.saturating_duration_since(Instant::now());
                let _ = self.shared.wake.wait_timeout(w, wait);
            }
        }
        self.leave();
    }

    /// Sends one instruction; false (and the problem noted) if it failed.
    fn ask(&mut self, instruction: &tb3_hw::dxl::Instruction, last_answer: &mut Instant) -> bool {
        let result = self.client.transact(instruction);
        lock_unpoisoned(&self.shared.stats).opencr = self.client.stats();
        match result {
            Ok(_) => {
                *last_answer = Instant::now();
                true
            }
            Err(e) => {
                if matches!(e, OpencrError::Device { .. }) {
                    // The board answered: it is there, it just refused.
                    *last_answer = Instant::now();
                }
                self.shared.problem(e.to_string());
                false
            }
        }
    }

    /// One sensor read into the odometry and the stats; the board's cmd_vel echo.
    fn read_sensors(
        &mut self,
        odometry: &mut Odometry,
        start: Instant,
        last_answer: &mut Instant,
    ) -> Option<[i32; 6]> {
        let result = self.client.read(table::READ_START, table::READ_LEN);
        lock_unpoisoned(&self.shared.stats).opencr = self.client.stats();
        let block = match result {
            Ok(block) => block,
            Err(e) => {
                if matches!(e, OpencrError::Device { .. }) {
                    *last_answer = Instant::now();
                }
                self.shared.problem(e.to_string());
                return None;
            }
        };
        *last_answer = Instant::now();
        let sensors = match Sensors::decode(&block) {
            Ok(s) => s,
            Err(e) => {
                self.shared.problem(format!("sensor block: {e}"));
                return None;
            }
        };
        let t_ns = start.elapsed().as_nanos() as u64;
        let orientation = if self.settings.use_imu {
            sensors.finite_orientation_wxyz()
        } else {
            None
        };
        odometry.update(
            sensors.wheel_position_ticks[0],
            sensors.wheel_position_ticks[1],
            orientation,
            t_ns,
        );
        let p = odometry.pose();
        let t = odometry.twist();
        let reading = OdomReading {
            pose: self
                .world_from_odom
                .compose(&Pose2::new(p.x_m, p.y_m, p.theta_rad)),
            v_mps: t.v_mps,
            omega_radps: t.omega_radps,
        };
        lock_unpoisoned(&self.shared.inbox).odom = Some(reading);
        let mut st = lock_unpoisoned(&self.shared.stats);
        st.sensor_reads += 1;
        st.battery_v = sensors.battery_voltage_v();
        st.device_status = sensors.device_status;
        Some(sensors.cmd_vel_x100)
    }

    /// The agent is leaving: a zero command, then torque off when set. Each is tried with the
    /// client's retries; if the board does not answer, the heartbeat has stopped anyway.
    fn leave(&mut self) {
        let mut last = Instant::now();
        if !self.ask(&table::cmd_vel_write(0.0, 0.0), &mut last) {
            tracing::error!(port = self.client.port_name(), "the zero command did not reach the OpenCR; the firmware stops the wheels 500 ms after the last heartbeat");
        } else {
            lock_unpoisoned(&self.shared.stats).cmd_vel_writes += 1;
        }
        if self.settings.torque_off_on_exit && !self.ask(&table::torque_write(false), &mut last) {
            tracing::warn!(
                port = self.client.port_name(),
                "torque could not be switched off"
            );
        }
    }
}

/// The next time a periodic task is due: one period on, or one period from now if it fell
/// behind (no burst of catch-up writes after a stall).
fn later(due: Instant, period: Duration, now: Instant) -> Instant {
    let next = due + period;
    if next <= now {
        now + period
    } else {
        next
    }
}

/// The LiDAR thread: revolutions into the inbox until the driver stops, then the stop command.
fn lidar_loop<L: Read + Write>(
    mut lidar: LidarStream<L>,
    shared: &Shared,
    ready: &tokio::sync::Notify,
    timeout: Duration,
) {
    let mut last_revolution = Instant::now();
    let mut previous: Option<tb3_hw::lidar::DecoderStats> = None;
    let mut warned = false;
    while !shared.stop.load(Ordering::SeqCst) {
        match lidar.pump() {
            Ok(Some(scan)) => {
                let stats = lidar.stats();
                let fault =
                    super::lidar::revolution_fault(previous.as_ref(), &stats, lidar.reported_hz());
                if let Some(reason) = &fault {
                    shared.problem(reason.clone());
                }
                previous = Some(stats);
                lock_unpoisoned(&shared.inbox).scan = Some((scan, fault));
                ready.notify_one();
                last_revolution = Instant::now();
                warned = false;
            }
            Ok(None) => {
                if !warned && last_revolution.elapsed() > timeout {
                    warned = true;
                    shared.problem(format!(
                        "no whole LiDAR revolution for {} ms: is the LiDAR connected, and is --lidar-model right?",
                        timeout.as_millis()
                    ));
                }
            }
            Err(e) => {
                let failure = format!("reading the LiDAR: {e}");
                shared.problem(failure.clone());
                lock_unpoisoned(&shared.inbox).failure = Some(failure);
                break;
            }
        }
        lock_unpoisoned(&shared.stats).lidar = lidar.stats();
    }
    if let Err(e) = lidar.stop() {
        tracing::warn!(error = %e, "the LiDAR's stop command was not sent");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::RobotModel;

    /// A Waffle is refused before any port is opened: the ports named here do not exist.
    #[test]
    fn a_waffle_is_refused_before_the_ports_are_opened() {
        let settings = Tb3Settings {
            opencr: "/nonexistent/opencr".into(),
            ..Default::default()
        };
        for model in [RobotModel::Waffle, RobotModel::WafflePi] {
            let base = BaseSettings {
                model,
                ..Default::default()
            };
            let Err(err) = Tb3Driver::open(&settings, &base, Arc::default()) else {
                panic!("{model} accepted");
            };
            assert!(matches!(err, Tb3Error::NotBurger(m) if m == model), "{err}");
            assert!(err.to_string().contains("--driver ros2"), "{err}");
        }
        // The Burger gets as far as the port.
        let Err(err) = Tb3Driver::open(&settings, &BaseSettings::default(), Arc::default()) else {
            panic!("a port that does not exist opened");
        };
        assert!(matches!(err, Tb3Error::Open { .. }), "{err}");
    }
}
