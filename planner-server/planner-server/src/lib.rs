//! The off-board planner around the planning core (`planner-core`): the Zenoh server for a
//! fleet ([`server`]), simulated runs in process ([`sim`]) or over Zenoh with the real agent
//! loop ([`netsim`]), in goal mode or filtering a teleop's nominal ([`teleop`]), the
//! evaluation suites ([`eval`]), reports ([`report`]) and figures
//! ([`figures`]), the `inspect` input files ([`inspect`]) and the plan-step bench
//! ([`bench`]); and the rules the command line applies, for every front end to share: which
//! obstacle models a fleet is not served with ([`served_model`]) and how an operator's goal
//! outranks the goals before it ([`operator_goal`]).

pub mod bench;
pub mod credentials;
pub mod eval;
pub mod figures;
pub mod inspect;
pub mod live;
pub mod neighbours;
pub mod netsim;
pub mod operator_goal;
pub mod ready;
pub mod record;
pub mod replay;
pub mod report;
pub mod runs;
pub mod served_model;
pub mod server;
pub mod sim;
pub mod study;
pub mod teleop;
pub mod transit;
