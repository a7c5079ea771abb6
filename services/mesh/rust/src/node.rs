//! A service's presence on the mesh.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use prost::{Message, Name};
use zenoh::bytes::Encoding;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

use crate::{decode, Clock, MeshArgs, MeshError};

/// A QoS class of `proto/KEYS.md`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// Never dropped (congestion control Block), high priority.
    Event,
    /// May be dropped under congestion; subscribers keep the latest.
    Stream,
}

impl Qos {
    fn congestion(self) -> CongestionControl {
        match self {
            Qos::Event => CongestionControl::Block,
            Qos::Stream => CongestionControl::Drop,
        }
    }
    fn priority(self) -> Priority {
        match self {
            Qos::Event => Priority::InteractiveHigh,
            Qos::Stream => Priority::Data,
        }
    }
}

fn encoding_for<M: Name>() -> Encoding {
    Encoding::APPLICATION_PROTOBUF.with_schema(M::full_name())
}

/// Decode a sample as `M`. Hot path: the encoding is `expected`
/// (`encoding_for::<M>()`, made once per subscription), compared without
/// building its string; any other is checked by [`decode`] for its error.
fn decode_sample<M: Message + Name + Default>(
    sample: &zenoh::sample::Sample,
    expected: &Encoding,
) -> Result<M, MeshError> {
    let key = sample.key_expr().as_str();
    let bytes = sample.payload().to_bytes();
    if sample.encoding() == expected {
        return decode::<M>(key, &bytes, None);
    }
    decode::<M>(key, &bytes, Some(&sample.encoding().to_string()))
}

/// Puts messages of one type on one key.
pub struct Publisher<M> {
    key: String,
    inner: zenoh::pubsub::Publisher<'static>,
    _type: std::marker::PhantomData<fn(M)>,
}

impl<M: Message + Name> Publisher<M> {
    pub fn put(&self, msg: &M) -> Result<(), MeshError> {
        self.inner
            .put(msg.encode_to_vec())
            .wait()
            .map_err(|e| MeshError::Zenoh(format!("{}: {e}", self.key)))
    }
    pub fn key(&self) -> &str {
        &self.key
    }
}

/// One thing a node declared on the mesh (or asked): what `GUIA_DECLARED_KEYS` reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Declared {
    /// `publisher`, `subscriber`, `queryable`, `query` or `liveliness`.
    pub kind: &'static str,
    /// The relative key (`base/odom`, `alive/map`).
    pub key: String,
    /// The message's full name (a query's or queryable's request); empty for a token.
    pub message: String,
    /// A query's or queryable's reply; empty otherwise.
    pub reply: String,
}

/// The environment variable naming the directory where each node writes
/// `<name>.<pid>.json`, the list of what it declared, once ready and at close.
pub const DECLARED_KEYS_ENV: &str = "GUIA_DECLARED_KEYS";

/// One service on the mesh: session, clock, liveliness token.
pub struct Node {
    name: String,
    robot_id: String,
    session: zenoh::Session,
    clock: Arc<Clock>,
    malformed: Arc<AtomicU64>,
    token: Mutex<Option<zenoh::liveliness::LivelinessToken>>,
    declared: Mutex<Vec<Declared>>,
}

impl Node {
    /// Open a session from the common flags; follows `clock` in sim mode.
    pub fn open(name: &str, args: &MeshArgs) -> Result<Node, MeshError> {
        crate::init_logging(name, &args.log_level);
        let session = zenoh::open(args.zenoh_config()?).wait()?;
        let node = Node {
            name: name.to_string(),
            robot_id: args.robot_id.clone(),
            session,
            clock: Arc::new(Clock::new(args.clock == "sim")),
            malformed: Arc::new(AtomicU64::new(0)),
            token: Mutex::new(None),
            declared: Mutex::new(Vec::new()),
        };
        if node.clock.is_sim() {
            let clock = node.clock.clone();
            node.subscribe_with::<guia_proto::common::v1::Clock, _>(
                crate::keys::CLOCK,
                move |c| clock.update(c.sim_time_s, c.rate, c.paused),
            )?;
        }
        tracing::info!(robot_id = %node.robot_id, clock = %args.clock, "{name} on the mesh");
        Ok(node)
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn robot_id(&self) -> &str {
        &self.robot_id
    }
    pub fn clock(&self) -> Arc<Clock> {
        self.clock.clone()
    }
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }
    /// Samples dropped because they did not decode as their key's type.
    pub fn malformed(&self) -> u64 {
        self.malformed.load(Ordering::Relaxed)
    }

    /// `guia/<robot_id>/<rel>`.
    pub fn key(&self, rel: &str) -> String {
        format!("guia/{}/{rel}", self.robot_id)
    }

    fn record(&self, kind: &'static str, rel: &str, message: &str, reply: &str) {
        let entry = Declared {
            kind,
            key: rel.to_string(),
            message: message.to_string(),
            reply: reply.to_string(),
        };
        let mut declared = self.declared.lock().unwrap_or_else(|e| e.into_inner());
        if !declared.contains(&entry) {
            declared.push(entry);
        }
    }

    /// What this node declared so far (and the keys it asked or may ask).
    pub fn declared(&self) -> Vec<Declared> {
        self.declared
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Declare up front that this node may query `rel` with `Q` for an `R`
    /// (a query made only on some code path): nothing goes on the wire, the
    /// declaration is only reported (`GUIA_DECLARED_KEYS`). `query` records
    /// a key too, when it is asked.
    pub fn asks<Q: Name, R: Name>(&self, rel: &str) {
        self.record("query", rel, &Q::full_name(), &R::full_name());
    }

    /// Write what was declared to `$GUIA_DECLARED_KEYS/<name>.<pid>.json`
    /// when the variable is set; a failure is logged, never fatal.
    pub fn write_declared(&self) {
        let Some(dir) = std::env::var_os(DECLARED_KEYS_ENV) else {
            return;
        };
        let list: Vec<serde_json::Value> = self
            .declared()
            .into_iter()
            .map(|d| {
                serde_json::json!({
                    "kind": d.kind, "key": d.key, "type": d.message, "reply": d.reply,
                })
            })
            .collect();
        let doc = serde_json::json!({"node": self.name, "declared": list});
        let path =
            std::path::Path::new(&dir).join(format!("{}.{}.json", self.name, std::process::id()));
        if let Err(e) = std::fs::write(&path, doc.to_string()) {
            tracing::warn!(path = %path.display(), error = %e, "could not write the declared keys");
        }
    }

    pub fn publisher<M: Message + Name>(
        &self,
        rel: &str,
        qos: Qos,
    ) -> Result<Publisher<M>, MeshError> {
        let key = self.key(rel);
        self.record("publisher", rel, &M::full_name(), "");
        let inner = self
            .session
            .declare_publisher(key.clone())
            .encoding(encoding_for::<M>())
            .congestion_control(qos.congestion())
            .priority(qos.priority())
            .express(true)
            .wait()?;
        Ok(Publisher {
            key,
            inner,
            _type: std::marker::PhantomData,
        })
    }

    /// Call `f(msg)` on a Zenoh thread for each valid sample; malformed ones
    /// are logged with their key and dropped.
    pub fn subscribe_with<M, F>(&self, rel: &str, f: F) -> Result<(), MeshError>
    where
        M: Message + Name + Default,
        F: Fn(M) + Send + Sync + 'static,
    {
        self.record("subscriber", rel, &M::full_name(), "");
        let malformed = self.malformed.clone();
        let expected = encoding_for::<M>();
        self.session
            .declare_subscriber(self.key(rel))
            .callback(move |sample| match decode_sample::<M>(&sample, &expected) {
                Ok(msg) => f(msg),
                Err(e) => {
                    malformed.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(error = %e, "dropped malformed message");
                }
            })
            .background()
            .wait()?;
        Ok(())
    }

    /// Send `wrap(msg)` into `tx` for each valid sample of `rel`: the way a
    /// service feeds its one event loop from many keys.
    pub fn forward<M, E, F>(
        &self,
        rel: &str,
        tx: &flume::Sender<E>,
        wrap: F,
    ) -> Result<(), MeshError>
    where
        M: Message + Name + Default,
        E: Send + 'static,
        F: Fn(M) -> E + Send + Sync + 'static,
    {
        let tx = tx.clone();
        self.subscribe_with::<M, _>(rel, move |m| {
            let _ = tx.send(wrap(m));
        })
    }

    /// A channel of the valid samples of `rel`.
    pub fn subscribe<M>(&self, rel: &str) -> Result<flume::Receiver<M>, MeshError>
    where
        M: Message + Name + Default + 'static,
    {
        let (tx, rx) = flume::unbounded();
        self.subscribe_with::<M, _>(rel, move |m| {
            let _ = tx.send(m);
        })?;
        Ok(rx)
    }

    /// Serve `rel`: `handler(request) -> reply`; a malformed request gets an
    /// error reply naming what is wrong.
    pub fn queryable<Q, R, F>(&self, rel: &str, handler: F) -> Result<(), MeshError>
    where
        Q: Message + Name + Default,
        R: Message + Name,
        F: Fn(Q) -> R + Send + Sync + 'static,
    {
        let key = self.key(rel);
        self.record("queryable", rel, &Q::full_name(), &R::full_name());
        let malformed = self.malformed.clone();
        let reply_key = key.clone();
        self.session
            .declare_queryable(key)
            .callback(move |query| {
                let request = match query.payload() {
                    Some(p) => {
                        let enc = query.encoding().map(|e| e.to_string());
                        decode::<Q>(&reply_key, &p.to_bytes(), enc.as_deref())
                    }
                    None => Ok(Q::default()),
                };
                let result = match request {
                    Ok(req) => {
                        let reply = handler(req);
                        query
                            .reply(reply_key.clone(), reply.encode_to_vec())
                            .encoding(encoding_for::<R>())
                            .wait()
                    }
                    Err(e) => {
                        malformed.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(key = %reply_key, error = %e, "dropped malformed query");
                        query.reply_err(format!("malformed request: {e}")).wait()
                    }
                };
                if let Err(e) = result {
                    tracing::warn!(key = %reply_key, error = %e, "could not reply");
                }
            })
            .background()
            .wait()?;
        Ok(())
    }

    /// Ask `rel`; the first valid reply, or an error naming the key.
    pub fn query<Q, R>(&self, rel: &str, request: &Q, timeout: Duration) -> Result<R, MeshError>
    where
        Q: Message + Name,
        R: Message + Name + Default,
    {
        let key = self.key(rel);
        self.record("query", rel, &Q::full_name(), &R::full_name());
        let replies = self
            .session
            .get(key.clone())
            .payload(request.encode_to_vec())
            .encoding(encoding_for::<Q>())
            .congestion_control(CongestionControl::Block)
            .priority(Priority::InteractiveHigh)
            .timeout(timeout)
            .wait()?;
        let mut errors = Vec::new();
        let expected = encoding_for::<R>();
        while let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => match decode_sample::<R>(sample, &expected) {
                    Ok(r) => return Ok(r),
                    Err(e) => errors.push(e.to_string()),
                },
                Err(err) => errors.push(
                    err.payload()
                        .try_to_string()
                        .map(|s| s.to_string())
                        .unwrap_or_default(),
                ),
            }
        }
        if errors.is_empty() {
            Err(MeshError::NoReply {
                key,
                timeout_s: timeout.as_secs_f64(),
            })
        } else {
            Err(MeshError::Reply {
                key,
                reason: errors.join("; "),
            })
        }
    }

    /// Declare `alive/<name>`: every interface of the service is declared.
    pub fn ready(&self) -> Result<(), MeshError> {
        let mut token = self.token.lock().unwrap_or_else(|e| e.into_inner());
        if token.is_none() {
            let rel = format!("{}/{}", crate::keys::ALIVE, self.name);
            self.record("liveliness", &rel, "", "");
            *token = Some(
                self.session
                    .liveliness()
                    .declare_token(self.key(&rel))
                    .wait()?,
            );
            drop(token);
            self.write_declared();
        }
        Ok(())
    }

    /// Declare readiness, block until SIGINT or SIGTERM, then close.
    pub fn wait_for_shutdown(&self) -> Result<(), MeshError> {
        let (tx, rx) = flume::bounded::<()>(1);
        ctrlc::set_handler(move || {
            let _ = tx.try_send(());
        })
        .map_err(|e| MeshError::Config(format!("signal handler: {e}")))?;
        self.ready()?;
        let _ = rx.recv();
        tracing::info!("{} stopping", self.name);
        self.close();
        Ok(())
    }

    pub fn close(&self) {
        self.write_declared();
        if let Some(token) = self.token.lock().unwrap_or_else(|e| e.into_inner()).take() {
            let _ = token.undeclare().wait();
        }
        let _ = self.session.close().wait();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::keys;
    use guia_proto::common::v1::{Incident, Pose2D};
    use guia_proto::map::v1::{TourReply, TourRequest};

    fn entry(kind: &'static str, key: &str, message: &str, reply: &str) -> Declared {
        Declared {
            kind,
            key: key.into(),
            message: message.into(),
            reply: reply.into(),
        }
    }

    #[test]
    fn a_node_records_what_it_declares_and_writes_it_once_ready() {
        let dir = std::env::temp_dir().join(format!("guia-declared-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::env::set_var(DECLARED_KEYS_ENV, &dir);
        let args = MeshArgs {
            mode: Some("peer".into()),
            listen: vec!["tcp/127.0.0.1:0".into()],
            no_multicast_scouting: true,
            robot_id: format!("declared{}", std::process::id()),
            clock: "wall".into(),
            log_level: "warning".into(),
            ..Default::default()
        };
        let node = Node::open("declared_test", &args).unwrap();
        let _pose = node
            .publisher::<Pose2D>(keys::BASE_ODOM, Qos::Stream)
            .unwrap();
        node.subscribe_with::<Incident, _>(keys::INCIDENTS, |_| {})
            .unwrap();
        node.asks::<TourRequest, TourReply>(keys::MAP_TOUR);
        node.ready().unwrap();
        let path = dir.join(format!("declared_test.{}.json", std::process::id()));
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        node.close();
        assert_eq!(
            node.declared(),
            vec![
                entry("publisher", "base/odom", "guia.common.v1.Pose2D", ""),
                entry("subscriber", "incidents", "guia.common.v1.Incident", ""),
                entry(
                    "query",
                    "map/tour",
                    "guia.map.v1.TourRequest",
                    "guia.map.v1.TourReply"
                ),
                entry("liveliness", "alive/declared_test", "", ""),
            ]
        );
        assert_eq!(doc["node"], "declared_test");
        assert_eq!(doc["declared"][2]["reply"], "guia.map.v1.TourReply");
        assert_eq!(doc["declared"].as_array().map(Vec::len), Some(4));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
