#!/usr/bin/env python3
# Session 33: of the dining chair / table collisions (overlap > 0.05 m^2, oriented footprints) in
# the layouts of a `cofs generate --out DIR` folder, how many have the table as the later object,
# and how many of those go away with the table 20% smaller in both directions (a table too big
# for its ring of chairs rather than off its centre). Usage: table_chair33.py DIR
import json,glob,math,sys
def box(o,scale=1.0):
    x,_,z=o['position']; hx,_,hz=o['half_size']; hx*=scale; hz*=scale
    c,s=math.cos(o['yaw']),math.sin(o['yaw'])
    return [(x+c*a+s*b, z-s*a+c*b) for a,b in [(-hx,-hz),(hx,-hz),(hx,hz),(-hx,hz)]]
def area(p): return 0.5*abs(sum(p[i-1][0]*p[i][1]-p[i][0]*p[i-1][1] for i in range(len(p))))
def clip(subj,clipp):
    # ensure ccw
    def ccw(p): return p if sum(p[i-1][0]*p[i][1]-p[i][0]*p[i-1][1] for i in range(len(p)))>0 else p[::-1]
    out=ccw(subj); cp=ccw(clipp)
    for i in range(len(cp)):
        a,b=cp[i-1],cp[i]; inp=out; out=[]
        if not inp: break
        def inside(p): return (b[0]-a[0])*(p[1]-a[1])-(b[1]-a[1])*(p[0]-a[0])>=0
        def inter(p,q):
            x1,y1=p;x2,y2=q;x3,y3=a;x4,y4=b
            d=(x1-x2)*(y3-y4)-(y1-y2)*(x3-x4)
            t=((x1-x3)*(y3-y4)-(y1-y3)*(x3-x4))/d
            return (x1+t*(x2-x1),y1+t*(y2-y1))
        for j in range(len(inp)):
            p,q=inp[j-1],inp[j]
            if inside(q):
                if not inside(p): out.append(inter(p,q))
                out.append(q)
            elif inside(p): out.append(inter(p,q))
    return out
def ov(o1,o2,s1=1,s2=1):
    p=clip(box(o1,s1),box(o2,s2)); return area(p) if len(p)>=3 else 0.0
stats=dict(pairs=0,later_table=0,fixed_by_shrink80=0)
for f in glob.glob(sys.argv[1]+'/layout_*.json'):
    d=json.load(open(f)); objs=d['objects']
    for ti,t in enumerate(objs):
        if t['class']!='dining_table': continue
        chairs=[(ci,c) for ci,c in enumerate(objs) if c['class']=='dining_chair' and ov(t,c)>0.05]
        for ci,c in chairs:
            stats['pairs']+=1
            if ti>ci:
                stats['later_table']+=1
                if ov(t,c,0.8,1)<=0.05: stats['fixed_by_shrink80']+=1
print(stats)
