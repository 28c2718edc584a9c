//! The classifier: a colour model's tables for each pixel format, compiled on first use, with its
//! confirming model and its light-corrected variants.

use super::lut::{ColourSpace, ColourTable, TableFileError};
use super::svm::SvmModel;
use super::white::Correction;
use std::sync::{Arc, OnceLock};

/// The colour tables for each pixel format, compiled from one model on first use (a table takes a
/// fraction of a second to build on the Cortex-A8, and a run needs only its camera's colour space).
/// It may carry a second, confirming classifier: a ball found with the first is refused when the
/// confirming one calls its inside background.
#[derive(Debug, Clone)]
pub struct Classifier {
    model: Arc<SvmModel>,
    tables: Arc<[OnceLock<ColourTable>; 3]>,
    confirm: Option<Arc<Classifier>>,
    /// False once the confirming tables are being compiled in the background.
    confirm_waits: bool,
    /// False once the light-corrected variants' tables are being compiled in the background.
    pub(super) corrections_wait: bool,
    /// The light its tables correct for ([`ColourTable::build_corrected`]).
    correction: Correction,
    /// Its variants for other light, by [`Correction::index`] ([`Classifier::corrected`]), shared
    /// by its clones.
    corrected: Arc<[OnceLock<Classifier>; Correction::COUNT]>,
}

impl Classifier {
    /// A classifier for `model`; tables are compiled when first needed.
    pub fn new(model: SvmModel) -> Self {
        Self::with_model(Arc::new(model), Correction::NONE)
    }

    fn with_model(model: Arc<SvmModel>, correction: Correction) -> Self {
        Classifier {
            model,
            tables: Arc::new([OnceLock::new(), OnceLock::new(), OnceLock::new()]),
            confirm: None,
            confirm_waits: true,
            corrections_wait: true,
            correction,
            corrected: Arc::new(std::array::from_fn(|_| OnceLock::new())),
        }
    }

    /// This classifier for frames in light that `correction` corrects for ([`white`]): the same
    /// model (and confirming model) whose tables classify each colour as it would look under
    /// neutral, well-exposed light. [`Correction::NONE`] is this classifier. Made once per
    /// correction and shared by every clone; its tables are compiled when first needed.
    pub fn corrected(&self, correction: Correction) -> &Classifier {
        if correction == Correction::NONE || self.correction != Correction::NONE {
            return self;
        }
        self.corrected[correction.index()].get_or_init(|| {
            let mut c = Self::with_model(self.model.clone(), correction);
            c.confirm = self
                .confirm
                .as_ref()
                .map(|k| Arc::new(k.corrected(correction).clone()));
            c.confirm_waits = self.confirm_waits;
            c
        })
    }

    /// True when this classifier's tables for `space` (and its confirming classifier's) are compiled.
    pub fn is_ready(&self, space: ColourSpace) -> bool {
        self.table_if_ready(space).is_some()
            && self
                .confirm
                .as_deref()
                .is_none_or(|k| k.table_if_ready(space).is_some())
    }

    /// The product's default: the bundled 2015 model, confirmed by the bundled model trained on every
    /// 2015 patch (skin, clothing, sky and stone as background, which the 2015 model never saw). The
    /// 2015 model finds small and blurred balls that the stricter one loses; the stricter one refuses
    /// the hands, arms and maroon clothing the 2015 model calls ball. The confirming tables are
    /// compiled once per process (445 support vectors: about 1.3 G Cortex-A8 instructions a table).
    pub fn bundled() -> Self {
        Classifier::new(super::svm::default_model()).with_confirm(Self::bundled_confirm())
    }

    /// The bundled confirming classifier, shared by every classifier of the process.
    pub fn bundled_confirm() -> Classifier {
        static CONFIRM: OnceLock<Classifier> = OnceLock::new();
        CONFIRM
            .get_or_init(|| Classifier::new(super::svm::confirm_model()))
            .clone()
    }

    /// This classifier, with `confirm` as its confirming classifier.
    pub fn with_confirm(mut self, confirm: Classifier) -> Self {
        self.confirm = Some(Arc::new(confirm));
        self
    }

    /// The confirming classifier, if any.
    pub fn confirm(&self) -> Option<&Classifier> {
        self.confirm.as_deref()
    }

    /// The model it was compiled from.
    pub fn model(&self) -> &SvmModel {
        &self.model
    }

    /// A classifier using tables compiled beforehand (`balltrack lut build`), so a model with many
    /// support vectors starts at once on the board. Spaces the tables lack are compiled on first use.
    ///
    /// # Errors
    /// [`TableFileError::Stale`] when a table was not compiled from `model`.
    pub fn with_tables(model: SvmModel, tables: Vec<ColourTable>) -> Result<Self, TableFileError> {
        let c = Self::new(model);
        let fp = c.model.fingerprint();
        for t in tables {
            if t.model_fingerprint() != fp {
                return Err(TableFileError::Stale {
                    table: t.model_fingerprint(),
                    model: fp,
                });
            }
            let _ = c.tables[Self::slot(t.space())].set(t);
        }
        Ok(c)
    }

    pub(super) fn slot(space: ColourSpace) -> usize {
        match space {
            ColourSpace::Rgb => 0,
            ColourSpace::YCbCrFull => 1,
            ColourSpace::YCbCrVideo => 2,
        }
    }

    /// The table for a colour space, compiled now if it was not yet.
    pub fn table(&self, space: ColourSpace) -> &ColourTable {
        self.tables[Self::slot(space)]
            .get_or_init(|| ColourTable::build_corrected(&self.model, space, self.correction))
    }

    /// Compiles now the tables for `space` that a frame will need: this classifier's and its
    /// confirming classifier's.
    pub fn prepare(&self, space: ColourSpace) {
        self.table(space);
        if let Some(k) = &self.confirm {
            k.table(space);
        }
    }

    /// The confirming classifier's table for a colour space: `None` without a confirming classifier,
    /// or while it is compiled elsewhere after [`Classifier::defer_confirm`].
    pub fn confirm_table(&self, space: ColourSpace) -> Option<&ColourTable> {
        let k = self.confirm.as_deref()?;
        match self.confirm_waits {
            true => Some(k.table(space)),
            false => k.table_if_ready(space),
        }
    }

    /// The table for a colour space if it is compiled already (never waits).
    pub fn table_if_ready(&self, space: ColourSpace) -> Option<&ColourTable> {
        self.tables[Self::slot(space)].get()
    }

    /// From now on, confirms only with confirming tables that are ready (until then every ball
    /// passes) instead of compiling them on first use; returns the confirming classifier, for the
    /// caller to compile its table elsewhere. The onboard program cannot wait, before its first frame,
    /// the seconds a table of hundreds of support vectors takes on the board.
    pub fn defer_confirm(&mut self) -> Option<Arc<Classifier>> {
        let k = self.confirm.clone()?;
        self.confirm_waits = false;
        Some(k)
    }

    /// From now on, a detector uses a light-corrected variant ([`Classifier::corrected`]) only once
    /// its tables are compiled, instead of compiling them when a frame first needs them, and notes
    /// that it wants it instead ([`super::detect::Detector::take_wanted_corrections`]); returns this
    /// classifier, whose variants (shared with it) the caller compiles elsewhere.
    pub fn defer_corrections(&mut self) -> Classifier {
        self.corrections_wait = false;
        self.clone()
    }
}
