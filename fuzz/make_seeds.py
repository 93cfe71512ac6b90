#!/usr/bin/env python3
"""Writes the hand-made seeds of fuzz/corpus/<harness>/ (run from fuzz/corpus/).

    cd fuzz/corpus && python3 ../make_seeds.py [VOLSEG]

A cube with three labels in every format and variant the readers know (ascii,
binary both byte orders, polygons, colour maps, homogeneous OFF, 3MF stored and
deflated with a component), the validator's byte layout (fuzz/validate.cpp),
SubmitJob streams (fuzz/submit_upload.cpp) and REST requests
(fuzz/rest_request.cpp). Draco seeds come from draco_encoder; with the path of
a volseg binary, `volseg fixture cube` is also written in each format.
"""
import subprocess, sys
import struct, zipfile, io, os
V=[(0,0,0),(10,0,0),(10,10,0),(0,10,0),(0,0,10),(10,0,10),(10,10,10),(0,10,10)]
F=[(0,2,1),(0,3,2),(4,5,6),(4,6,7),(0,1,5),(0,5,4),(1,2,6),(1,6,5),(2,3,7),(2,7,6),(3,0,4),(3,4,7)]
L=[0,0,1,1,0,0,2,2,0,0,1,1]
C={0:(255,0,0,255),1:(0,255,0,255),2:(0,0,255,128)}
def w(d,name,data):
    os.makedirs(d,exist_ok=True); open(os.path.join(d,name),'wb').write(data if isinstance(data,bytes) else data.encode())
# OBJ
s="# cube\no cube\n"+"".join("v %g %g %g\n"%v for v in V)
cur=None
for f,l in zip(F,L):
    if l!=cur: s+="usemtl m%d\n"%l; cur=l
    s+="f %d %d %d\n"%tuple(i+1 for i in f)
w('read_obj','cube.obj',s)
w('read_obj','quad_groups.obj',"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\ng a\nusemtl red\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -2 -1\ns off\nl 1 2\n")
# PLY ascii
def plyhdr(fmt,label=True,color=True,extra=""):
    h="ply\nformat %s 1.0\ncomment volseg_label 1 #00ff00ff green\n"%fmt
    h+="element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"%len(V)
    h+="element face %d\nproperty list uchar int vertex_indices\n"%len(F)
    if label: h+="property int label\n"
    if color: h+="property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
    return h+extra+"end_header\n"
s=plyhdr("ascii")+"".join("%g %g %g\n"%v for v in V)+"".join("3 %d %d %d %d %d %d %d %d\n"%(f+(l,)+C[l]) for f,l in zip(F,L))
w('read_ply_ascii','cube_label_rgba.ply',s)
s=plyhdr("ascii",label=False)+"".join("%g %g %g\n"%v for v in V)+"".join("3 %d %d %d %d %d %d %d\n"%(f+C[l]) for f,l in zip(F,L))
w('read_ply_ascii','cube_rgba.ply',s)
s="ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nelement edge 1\nproperty int vertex1\nproperty int vertex2\nelement face 1\nproperty list uint short vertex_index\nproperty float red\nproperty float green\nproperty float blue\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 1\n4 0 1 2 3 0.5 0.25 1\n"
w('read_ply_ascii','quad_float_colour.ply',s)
# PLY binary
def plybin(endian):
    fmt="binary_little_endian" if endian=='<' else "binary_big_endian"
    b=plyhdr(fmt).encode()
    for v in V: b+=struct.pack(endian+"fff",*v)
    for f,l in zip(F,L): b+=struct.pack(endian+"Biiii",3,*f,l)+bytes(C[l])
    return b
w('read_ply_binary','cube_le.ply',plybin('<'))
w('read_ply_binary','cube_be.ply',plybin('>'))
b=("ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty uchar x\nproperty uchar y\nproperty uchar z\nelement face 1\nproperty list ushort uint vertex_indices\nproperty ushort label\nend_header\n").encode()
b+=bytes([0,0,0,1,0,0,1,1,0,0,1,0])+struct.pack("<HIIIIH",4,0,1,2,3,7)
w('read_ply_binary','quad_uchar.ply',b)
# OFF
s="OFF\n# volseg_label 2 #0000ff80 blue\n%d %d 0\n"%(len(V),len(F))+"".join("%g %g %g\n"%v for v in V)+"".join("3 %d %d %d %d %d %d %d\n"%(f+C[l]) for f,l in zip(F,L))
w('read_off','cube_rgba.off',s)
s="COFF\n4 2 0\n0 0 0 1 1 1 1\n1 0 0 1 1 1 1\n1 1 0 1 1 1 1\n0 1 0 1 1 1 1\n4 0 1 2 3 0.5 0.5 0.5\n3 0 2 3 7\n"
w('read_off','quad_colormap.off',s)
s="4OFF 4 1 0\n0 0 0 1\n2 0 0 2\n1 1 0 1\n0 1 0 0.5\n3 0 1 2\n"
w('read_off','homogeneous.off',s)
# STL ascii
def nrm(a,b,c): return (0,0,0)
s="solid cube\n"
for f in F:
    s+="  facet normal 0 0 0\n    outer loop\n"+"".join("      vertex %g %g %g\n"%V[i] for i in f)+"    endloop\n  endfacet\n"
s+="endsolid cube\n"
w('read_stl_ascii','cube.stl',s)
w('read_stl_ascii','quad_two_solids.stl',"solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid a\nsolid b\nendsolid\n")
b=b"binary stl".ljust(80,b' ')+struct.pack("<I",len(F))
for f in F: b+=struct.pack("<3f",0,0,0)+b"".join(struct.pack("<3f",*V[i]) for i in f)+b"\0\0"
w('read_stl_binary','cube.stl',b)
b=b"solid but binary".ljust(80,b' ')+struct.pack("<I",1)+struct.pack("<12f",0,0,1,0,0,0,1,0,0,0,1,0)+b"\0\0"
w('read_stl_binary','solid_header_one_facet.stl',b)
# 3MF
model='''<?xml version="1.0" encoding="UTF-8"?>
<model unit="millimeter" xml:lang="en-US" xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02" xmlns:m="http://schemas.microsoft.com/3dmanufacturing/material/2015/02">
 <resources>
  <basematerials id="1"><base name="red" displaycolor="#FF0000FF"/><base name="green" displaycolor="#00FF00FF"/><base name="blue" displaycolor="#0000FF80"/></basematerials>
  <m:colorgroup id="3"><m:color color="#123456"/></m:colorgroup>
  <object id="2" type="model" pid="1" pindex="0" name="cube"><mesh><vertices>
'''+"".join('<vertex x="%g" y="%g" z="%g"/>\n'%v for v in V)+'</vertices><triangles>\n'+"".join('<triangle v1="%d" v2="%d" v3="%d" pid="1" p1="%d"/>\n'%(f+(l,)) for f,l in zip(F,L))+'''</triangles></mesh></object>
  <object id="4" type="model"><components><component objectid="2" transform="1 0 0 0 1 0 0 0 1 20 0 0"/></components></object>
 </resources>
 <build><item objectid="2"/><item objectid="4" transform="0.5 0 0 0 0.5 0 0 0 0.5 0 0 0"/></build>
</model>
'''
ct='<?xml version="1.0" encoding="UTF-8"?><Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types"><Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/><Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>'
rels='<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>'
for name,comp in (("cube_stored.3mf",zipfile.ZIP_STORED),("cube_deflated.3mf",zipfile.ZIP_DEFLATED)):
    bio=io.BytesIO()
    with zipfile.ZipFile(bio,'w',comp) as z:
        z.writestr('[Content_Types].xml',ct); z.writestr('_rels/.rels',rels); z.writestr('3D/3dmodel.model',model)
    w('read_3mf',name,bio.getvalue())
# validate seeds: n, flags, coords int8, tris (i,j,k,label)
def venc(Vs,Fs,Ls,flags=0):
    b=bytes([len(Vs),flags])
    for v in Vs: b+=struct.pack("3b",*v)
    for f,l in zip(Fs,Ls): b+=bytes(list(f)+[l])
    return b
w('validate','cube.bin',venc(V,F,L))
V2=V+[(x+20,y,z) for x,y,z in V]; F2=F+[tuple(i+8 for i in f) for f in F]
w('validate','two_cubes.bin',venc(V2,F2,L+L))
V3=V+[(x//5+4,y//5+4,z//5+4) for x,y,z in V]
w('validate','nested_cubes.bin',venc(V3,F2,L+L,1))
w('validate','inward_cube.bin',venc(V,[(a,c,b) for a,b,c in F],L))
w('validate','open_box.bin',venc(V,F[:-1],L[:-1]))
w('validate','tetra_nan.bin',venc([(0,0,0),(10,0,0),(0,10,0),(-128,0,10)],[(0,2,1),(0,1,3),(1,2,3),(2,0,3)],[0,1,2,3]))
V4=V+[(x+5,y+5,z+5) for x,y,z in V]
w('validate','intersecting_cubes.bin',venc(V4,F2,L+L))

# Draco: libdraco's encoder (both connectivity methods); must precede the
# SubmitJob streams, which carry one of them.
os.makedirs('read_draco', exist_ok=True)
for name, src, opts in (("cube_edgebreaker.drc", "read_ply_binary/cube_le.ply", ["-cl", "10", "-qp", "11"]),
                        ("cube_sequential.drc", "read_ply_binary/cube_le.ply", ["-cl", "0", "-qp", "0"]),
                        ("cube_obj.drc", "read_obj/cube.obj", ["-cl", "7"])):
    subprocess.run(["draco_encoder", "-i", src, "-o", "read_draco/" + name] + opts, check=True,
                   stdout=subprocess.DEVNULL)
def varint(n):
    b=b''
    while True:
        x=n&0x7f; n>>=7
        if n: b+=bytes([x|0x80])
        else: return b+bytes([x])
def field(num,wt,payload):
    key=varint((num<<3)|wt)
    if wt==2: return key+varint(len(payload))+payload
    return key+payload
def delim(m): return varint(len(m))+m
def header(fmt,total,opts=b''):
    h=field(1,2,opts)+field(3,2,b'fuzz')+field(4,2,b'cube')
    if total: h+=field(5,0,varint(total))
    if fmt: h+=field(6,0,varint(fmt))
    return field(1,2,h)
def chunk(b): return field(2,2,b)
os.makedirs('submit_upload',exist_ok=True)
drc=open('read_draco/cube_edgebreaker.drc','rb').read()
ply=open('read_ply_binary/cube_le.ply','rb').read()
# options: validate{max_labels=3}, discretize{target_tets=2000}
opts=field(1,2,field(1,0,varint(3)))+field(2,2,field(1,0,varint(2000)))
open('submit_upload/draco_one_chunk.bin','wb').write(delim(header(0,len(drc),opts))+delim(chunk(drc)))
half=len(ply)//2
open('submit_upload/ply_two_chunks.bin','wb').write(delim(header(1,len(ply)))+delim(chunk(ply[:half]))+delim(chunk(ply[half:])))
# rest_request seeds
os.makedirs('rest_request',exist_ok=True)
open('rest_request/stl_options.txt','w').write("model/stl; charset=binary\nbytes=0-99\ndiscretize.target_tets=3000\npartition.proposal=rbf\nvalidate.check_self_intersections=false\nsmoothing.min_thickness_mm=1.5\nseed=42\n--\nsolid x\n")
open('rest_request/octet_suffix_range.txt','w').write("application/octet-stream\nbytes=-500\nverify=true\npart_format=PART_FORMAT_3MF\ndiscretize.max_edge_mm=-1\n--\nply\nformat ascii 1.0\n")
open('rest_request/bad_params.txt','w').write("Model/X-PLY \nbytes=5-\ndiscretize=3\nnope.x=1\nvalidate.max_labels=99999999999\ndiscretize.radius_edge_ratio=1e400\n--\nOFF\n")

if len(sys.argv) > 1:
    # The others are over the readers' 16 KB max_len.
    for harness, ext in (("read_3mf", "3mf"), ("read_draco", "drc")):
        subprocess.run([sys.argv[1], "fixture", "cube", "-o", "%s/volseg_cube.%s" % (harness, ext)], check=True,
                       stdout=subprocess.DEVNULL)
    drc = open('read_draco/volseg_cube.drc', 'rb').read()
    open('submit_upload/volseg_cube_three_chunks.bin', 'wb').write(
        delim(header(0, len(drc))) + b"".join(delim(chunk(drc[i:i + 400])) for i in range(0, len(drc), 400)))
