//! The router's access control: deny by default, then one policy per role that allows
//! exactly the keys and messages that role needs (the table in the module doc of
//! [`crate::credentials`]).

use super::{OPERATOR_USER, PLANNER_USER};
use proto::keys::Keys;
use proto::RobotId;
use serde_json::{json, Value};

/// The access-control section of the router's config.
pub fn access_control(keys: &Keys, robots: &[RobotId], tls: bool) -> Value {
    let p = keys.prefix();
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let subject = |id: &str, users: Vec<&str>| {
        let mut s = json!({ "id": id, "usernames": users });
        if tls {
            // Both must match: the password's user and the certificate's common name.
            s["cert_common_names"] = json!(users);
        }
        s
    };
    /// Adds an allow rule and returns its id.
    fn grant(
        rules: &mut Vec<Value>,
        id: String,
        flow: &str,
        msgs: &[&str],
        k: Vec<String>,
    ) -> String {
        rules.push(json!({
            "id": id, "permission": "allow", "flows": [flow], "messages": msgs, "key_exprs": k,
        }));
        id
    }

    let mut every_user: Vec<&str> = vec![PLANNER_USER, OPERATOR_USER];
    every_user.extend(robots.iter().map(RobotId::as_str));
    let decl = grant(
        &mut rules,
        "declarations".into(),
        "ingress",
        &[
            "declare_subscriber",
            "declare_queryable",
            "declare_liveliness_subscriber",
            "liveliness_query",
        ],
        vec![format!("{p}/**")],
    );
    rules.last_mut().expect("just pushed")["flows"] = json!(["ingress", "egress"]);
    subjects.push(subject("fleet-users", every_user));
    policies.push(json!({ "rules": [decl], "subjects": ["fleet-users"] }));

    let status = keys.all_statuses();
    let planner_alive = keys.all_planners_alive();
    let all = |leaf: &str| keys.all(leaf);

    let planner_rules = vec![
        grant(
            &mut rules,
            "planner-puts".into(),
            "ingress",
            &["put"],
            vec![all("cmd"), all("telemetry"), all("goal_event")],
        ),
        grant(
            &mut rules,
            "planner-replies".into(),
            "ingress",
            &["reply"],
            vec![status.clone()],
        ),
        grant(
            &mut rules,
            "planner-token".into(),
            "ingress",
            &["liveliness_token"],
            vec![planner_alive.clone()],
        ),
        grant(
            &mut rules,
            "planner-receives".into(),
            "egress",
            &["put"],
            vec![all("scan"), all("odom"), all("goal")],
        ),
        grant(
            &mut rules,
            "planner-sees-the-fleet".into(),
            "egress",
            &["liveliness_token"],
            // The robots' tokens, and the other planners' (they share the robots).
            vec![all("alive"), planner_alive.clone()],
        ),
        grant(
            &mut rules,
            "planner-answers".into(),
            "egress",
            &["query"],
            vec![status.clone()],
        ),
        // A joining planner asks the others for the robots' goals.
        grant(
            &mut rules,
            "planner-asks".into(),
            "ingress",
            &["query"],
            vec![status.clone()],
        ),
        grant(
            &mut rules,
            "planner-hears".into(),
            "egress",
            &["reply"],
            vec![status.clone()],
        ),
    ];
    subjects.push(subject("planner", vec![PLANNER_USER]));
    policies.push(json!({ "rules": planner_rules, "subjects": ["planner"] }));

    let operator_rules = vec![
        grant(
            &mut rules,
            "operator-goals".into(),
            "ingress",
            &["put"],
            // Goals, and filter mode's nominal commands (a teleop on the operator's side).
            vec![all("goal"), all("nominal")],
        ),
        grant(
            &mut rules,
            "operator-asks".into(),
            "ingress",
            &["query"],
            vec![status.clone()],
        ),
        grant(
            &mut rules,
            "operator-telemetry".into(),
            "egress",
            &["put"],
            // And what became of the goals it sent (`goal --wait`).
            vec![all("telemetry"), all("goal_event")],
        ),
        grant(
            &mut rules,
            "operator-hears".into(),
            "egress",
            &["reply"],
            vec![status],
        ),
    ];
    subjects.push(subject("operator", vec![OPERATOR_USER]));
    policies.push(json!({ "rules": operator_rules, "subjects": ["operator"] }));

    for r in robots {
        let robot_rules = vec![
            grant(
                &mut rules,
                format!("robot-{r}-puts"),
                "ingress",
                &["put"],
                vec![keys.scan(r), keys.odom(r), keys.goal(r)],
            ),
            grant(
                &mut rules,
                format!("robot-{r}-token"),
                "ingress",
                &["liveliness_token"],
                vec![keys.alive(r)],
            ),
            grant(
                &mut rules,
                format!("robot-{r}-receives"),
                "egress",
                &["put"],
                vec![keys.cmd(r), keys.goal(r), keys.nominal(r)],
            ),
            grant(
                &mut rules,
                format!("robot-{r}-sees-planners"),
                "egress",
                &["liveliness_token"],
                vec![planner_alive.clone()],
            ),
        ];
        let id = format!("robot-{r}");
        subjects.push(subject(&id, vec![r.as_str()]));
        policies.push(json!({ "rules": robot_rules, "subjects": [id] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_acl_denies_by_default_and_names_each_robots_own_keys() {
        let robots = ["tb3_0", "tb3_1"].map(|r| RobotId::new(r).expect("id"));
        let acl = access_control(&Keys::default(), &robots, true);
        assert_eq!(acl["default_permission"], "deny");
        let rules = acl["rules"].as_array().expect("rules");
        let rule = |id: &str| {
            rules
                .iter()
                .find(|r| r["id"] == id)
                .unwrap_or_else(|| panic!("{id}"))
        };
        assert_eq!(
            rule("robot-tb3_1-puts")["key_exprs"],
            json!(["fleet/tb3_1/scan", "fleet/tb3_1/odom", "fleet/tb3_1/goal"])
        );
        assert_eq!(rule("robot-tb3_1-receives")["flows"], json!(["egress"]));
        let subjects = acl["subjects"].as_array().expect("subjects");
        let s = subjects
            .iter()
            .find(|s| s["id"] == "robot-tb3_1")
            .expect("subject");
        assert_eq!(s["usernames"], json!(["tb3_1"]));
        assert_eq!(s["cert_common_names"], json!(["tb3_1"]));
        // No rule lets anyone put a command but the planner.
        for r in rules {
            let puts = r["messages"]
                .as_array()
                .expect("messages")
                .contains(&json!("put"));
            let cmd = r["key_exprs"].to_string().contains("cmd");
            if puts && cmd && r["flows"] == json!(["ingress"]) {
                assert_eq!(r["id"], "planner-puts");
            }
        }
    }
}
