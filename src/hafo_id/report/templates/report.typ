// hafo-id validation report (whole prototype or one dataset).
//
// Every number on these pages comes from data.json, which hafo_id.report.build
// gathers from the files the pipeline wrote (ingest.json, identified/*.json,
// tables/*.csv, diagnosis.json); nothing is typed in here.  Numbers arrive as
// strings already rounded to 3 significant digits ("1.39e-7"); `num` only
// typesets them (true minus sign, x 10 with a superscript exponent).

#let d = json(sys.inputs.at("data", default: "data.json"))

#set document(title: d.title, author: "hafo-id " + d.provenance.package_version)
#set text(font: "Libertinus Serif", size: 10pt, lang: "en")
#set par(justify: true, leading: 0.6em)
#set heading(numbering: "1.1")
#show heading.where(level: 1): it => { v(0.8em); it; v(0.3em) }
#show raw: set text(font: "DejaVu Sans Mono", size: 7.5pt)
#show figure.caption: set text(size: 8.5pt)
#set table(stroke: (x, y) => if y == 0 { (bottom: 0.6pt) } else { none }, inset: (x: 4pt, y: 2.5pt))
#show table: set text(size: 8pt)
#show table.cell.where(y: 0): set text(weight: "bold")

#set page(
  paper: "a4",
  margin: (x: 2.2cm, top: 2.4cm, bottom: 2.2cm),
  header: context {
    if counter(page).get().first() > 1 [
      #set text(size: 8pt, fill: luma(90))
      #d.title #h(1fr) #d.subtitle
      #line(length: 100%, stroke: 0.3pt + luma(150))
    ]
  },
  footer: context [
    #set text(size: 8pt, fill: luma(90))
    hafo-id #d.provenance.package_version · commit #d.provenance.git_short · built #d.provenance.build_date
    #h(1fr) page #counter(page).display() of #counter(page).final().first()
  ],
)

// ---------------------------------------------------------------- helpers
#let num(s) = {
  if s == none { [—] } else {
    let t = s.replace("-", "−")
    let p = t.split("e")
    if p.len() == 1 { t } else { [#p.at(0)#h(0.12em)×#h(0.12em)10#super(p.at(1))] }
  }
}

#let unit(u) = if u == none or u == "" or u == "1" { [] } else { [#h(0.2em)#u] }

#let status(s) = if s == "pass" {
  text(fill: rgb("#1b5e20"), weight: "bold", "pass")
} else if s == "FAIL" {
  text(fill: rgb("#b71c1c"), weight: "bold", "FAIL")
} else { s }

#let cell(c) = {
  if c == none { [—] }
  else if type(c) == str { c }
  else if type(c) == dictionary {
    if "num" in c {
      num(c.num)
      if c.at("pm", default: none) != none [ ± #num(c.pm)]
      unit(c.at("unit", default: none))
      if c.at("status", default: none) != none [ #text(size: 0.9em, status(c.status))]
    }
    else if "status" in c { status(c.status) }
    else if "flag" in c { text(fill: rgb("#b71c1c"), weight: "bold", c.flag) }
    else if "code" in c { raw(c.code) }
    else if "em" in c { emph(c.em) }
    else { repr(c) }
  } else { str(c) }
}

#let para(segs) = {
  for s in segs {
    if type(s) == str { s }
    else if "b" in s { strong(s.b) }
    else { cell(s) }
  }
}

#let tbl(t) = {
  let n = t.header.len()
  let al = t.at("align", default: none)
  figure(
    table(
      columns: t.at("columns", default: n),
      align: if al == none { (x, y) => if x == 0 { left } else { right } } else {
        (x, y) => (left: left, right: right, center: center).at(al.at(x))
      },
      table.header(..t.header.map(h => [#h])),
      ..t.rows.flatten().map(cell),
    ),
    caption: if t.at("caption", default: none) == none { none } else { t.caption },
    kind: table,
  )
}

#let note(s) = block(fill: luma(240), inset: 6pt, radius: 2pt, width: 100%, text(size: 9pt, s))

// a figure at its own size, scaled down only to the text width (its text is then >= 7 pt)
#let fig(f) = figure(image(f.path, width: f.at("width_frac", default: 1.0) * 100%), caption: f.caption)

// ---------------------------------------------------------------- first page: the answer
#align(center)[
  #text(size: 17pt, weight: "bold", d.title) \
  #v(0.2em)
  #text(size: 11pt, d.subtitle)
]
#v(0.6em)

= The answer
#let a = d.answer
*Verdict.* #para(a.verdict)
#for g in a.diagnoses [
  #if "not_run" in g { note(para(g.not_run)) } else [
    #if g.many [*Diagnosis of #g.dataset.*]
    #for t in g.trust [#para(t) ]

    #para(g.selected)
    #tbl(g.before_after_table)
    #if g.effects_table != none { tbl(g.effects_table) }
    *What stays unexplained.* #for u in g.unexplained [#para(u) ]
    #if g.rivals.len() > 0 [

      *Rival explanations the data do not separate:*
      #for r in g.rivals [- #para(r)]
    ]

    *What to record next:*
    #for n in g.next [- #para(n)]
  ]
]
#text(size: 9pt)[Datasets: #d.provenance.datasets.join(", "). The raw-file hashes, the results files
read and the configuration of the run are in Appendix A (Provenance and configuration).]

// ---------------------------------------------------------------- data
#pagebreak(weak: true)
= Data overview
#para(d.data_intro)
#for ds in d.datasets [
  == #ds.id
  #para(ds.summary)
  #tbl(ds.runs_table)
  #tbl(ds.channels_table)
  #if ds.at("fallbacks_table", default: none) != none { tbl(ds.fallbacks_table) }
  #for w in ds.warnings [- _Ingestion warning:_ #w]
  #if ds.figure != none { fig(ds.figure) } else { note(ds.figure_note) }
]

// ---------------------------------------------------------------- parameters
= Identified parameters
#para(d.parameters_intro)
#for st in d.stages [
  == #st.title
  #if not st.ran { note(para(st.not_run)) } else [
    #para(st.summary)
    #if st.flags.len() > 0 [
      #note[*FLAG* — #st.flags.len() flag(s) on this fit:
        #for f in st.flags [- #f]]
    ]
    #tbl(st.parameters_table)
    #if st.at("correlations_table", default: none) != none { tbl(st.correlations_table) }
    #if st.at("fit_table", default: none) != none { tbl(st.fit_table) }
    #for t in st.tables { tbl(t) }
  ]
]

// ---------------------------------------------------------------- figures
= Comparison figures
#para(d.figures_intro)
#if d.figure_stages.filter(st => st.ran or st.figures.len() > 0).len() == 0 {
  note[No comparison figure: no stage that draws one has run.]
}
#for st in d.figure_stages [
  #if st.ran or st.figures.len() > 0 [
    == #st.title
    #if st.figures.len() == 0 { note[No figure of this stage was found in the figures folder.] }
    #for f in st.figures { fig(f) }
    #for f in st.figures_not_embedded [- #f]
  ]
]

// ---------------------------------------------------------------- metrics
= Validation metrics
#let m = d.metrics
#if not m.ran { note(para(m.not_run)) } else [
  #para(m.intro)
  #tbl(m.thresholds_table)
  #tbl(m.summary_table)
  #para(m.verdict)
  #tbl(m.runs_table)
]

// ---------------------------------------------------------------- diagnosis
= Diagnosis
// one diagnosis per lift-test dataset (diagnosis/<id>.json); with several, each under its dataset
#let many = d.diagnoses.len() > 1
#let dl = if many { 3 } else { 2 }
#for g in d.diagnoses [
  #if many [== Diagnosis of #g.at("dataset", default: "") — #raw(g.at("file", default: ""))]
  #if not g.ran { note(para(g.not_run)) } else [
    #heading(level: dl)[What the residual was]
    #for s in g.residual { par(para(s)) }
    #heading(level: dl)[Candidate effects]
    #para(g.candidates_intro)
    #tbl(g.candidates_table)
    #heading(level: dl)[Selected effects and the error they removed]
    #for s in g.selected { par(para(s)) }
    #tbl(g.before_after_table)
    #if g.steps_table != none { tbl(g.steps_table) }
    #heading(level: dl)[What stays unexplained]
    #for s in g.unexplained { par(para(s)) }
    #if g.at("located_table", default: none) != none { tbl(g.located_table) }
  ]
]

// ---------------------------------------------------------------- benchmark
#let bm = d.at("benchmark", default: none)
#if bm != none [
== Benchmark of the diagnosis (Monte Carlo)
#if not bm.ran { note(para(bm.not_run)) } else [
  #para(bm.intro)
  #tbl(bm.recall_table)
  #tbl(bm.summary_table)
  #if bm.figure != none { fig(bm.figure) }
  #for n in bm.notes [- #para(n)]
]
]

// ---------------------------------------------------------------- design
= Design
#let de = d.design
#if not de.ran { note(para(de.not_run)) } else [
  #for pp in de.paragraphs { par(para(pp)) }
  #for t in de.tables { tbl(t) }
  #for f in de.at("figures", default: ()) { fig(f) }
  #for f in de.at("figures_not_embedded", default: ()) [- #f]
]

// ---------------------------------------------------------------- limitations
= Limitations
#for s in d.limitations.fixed [- #para(s)]
#if d.limitations.run.len() > 0 [
  *Of this run:*
  #for s in d.limitations.run [- #para(s)]
]

// ---------------------------------------------------------------- appendix: provenance
#pagebreak(weak: true)
#counter(heading).update(0)
#set heading(numbering: "A.1")
= Provenance and configuration

#let p = d.provenance
#table(
  columns: (auto, 1fr),
  stroke: none,
  align: (left, left),
  [*Datasets*], [#p.datasets.join(", ")],
  [*Package*], [hafo-id #p.package_version],
  [*Git commit*], [#raw(p.git_commit)#if p.git_dirty [ (working tree has uncommitted changes)]],
  [*Build date*], [#p.build_date],
  [*Results read*], [#set text(size: 8pt); #set par(justify: false); #p.results_read.map(raw).join(", ")],
)

#text(weight: "bold", size: 9pt)[SHA-256 of every raw file]
#table(
  columns: (auto, auto, 1fr),
  align: left,
  table.header([dataset], [file], [sha256]),
  ..p.raw_files.map(r => ([#r.dataset], [#r.file], raw(r.sha256))).flatten(),
)
#for s in p.stage_checks [
  - #para(s)
]

#text(weight: "bold", size: 9pt)[Configuration of the run]
#block(fill: luma(245), inset: 5pt, width: 100%, raw(p.config_yaml, lang: "yaml", block: true))
